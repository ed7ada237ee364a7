"""A client that speaks viser's websocket protocol without a browser (tests and benchmarks).

It sends what a page sends (a first camera message, GUI updates) and decodes what the server
sends back (zstd-compressed msgpack batches of messages, binary buffers after them), so many
of them can load a server, and crafted ones can send what no page would.
"""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import msgspec
import viser
import websockets
import zstandard
from viser import _messages as messages

_local = threading.local()  # one decompressor per thread: making one per frame costs


def run_coroutine(coroutine, timeout: float) -> Any:
    """Run `coroutine` to its end in a thread of its own: a test process that has started
    Playwright's sync API has an event loop running in its main thread already."""
    outcome: dict[str, Any] = {}

    def target() -> None:
        try:
            outcome["value"] = asyncio.run(asyncio.wait_for(coroutine, timeout=timeout))
        except BaseException as error:  # handed to the caller's thread
            outcome["error"] = error

    thread = threading.Thread(target=target, name="protocol-client")
    thread.start()
    thread.join()
    if "error" in outcome:
        raise outcome["error"]
    return outcome.get("value")


def decode_frame(frame: bytes) -> list[dict[str, Any]]:
    if not hasattr(_local, "zstd"):
        _local.zstd = zstandard.ZstdDecompressor()
    size = int.from_bytes(frame[:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = _local.zstd.decompress(frame[16 : 16 + compressed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


def reshapes(batch: list[dict[str, Any]], prefix: str) -> bool:
    """Whether a batch adds or removes a scene node whose name starts with `prefix`."""
    return any(
        m["type"] != "SceneNodeUpdateMessage"
        and m["type"].endswith("Message")
        and "name" in m
        and str(m["name"]).startswith(prefix)
        and (m["type"] == "RemoveSceneNodeMessage" or "props" in m)
        for m in batch
    )


def page_text(message: dict[str, Any]) -> str:
    """The text a GUI message puts on the page (a markdown's content, new or updated, which
    an update carries as `_markdown`), or ''."""
    fields = {**message.get("props", {}), **message.get("updates", {})}
    texts = [fields.get(key) for key in ("content", "_markdown")]
    return " ".join(text for text in texts if isinstance(text, str))


def said_at(heard: list[tuple[float, bool]], when: float) -> bool:
    """Whether the page's text last heard before `when` held what was listened for."""
    said = [holds for at, holds in heard if at <= when]
    return bool(said) and said[-1]


def moves(batch: list[dict[str, Any]], prefix: str) -> bool:
    """Whether a batch moves a scene node whose name starts with `prefix`."""
    return any(
        m["type"] == "SceneNodeUpdateMessage" and str(m.get("name", "")).startswith(prefix)
        for m in batch
    )


def encode(message: messages.Message) -> bytes:
    return msgspec.msgpack.encode(message.as_serializable_dict())


CAMERA = messages.ViewerCameraMessage(
    wxyz=(1.0, 0.0, 0.0, 0.0),
    position=(0.0, -6.0, 4.0),
    fov=1.0,
    near=0.01,
    far=100.0,
    image_height=720,
    image_width=1280,
    look_at=(0.0, 0.0, 0.0),
    up_direction=(0.0, 0.0, 1.0),
)


@dataclass
class ProtocolClient:
    url: str
    gui: dict[str, dict[str, Any]] = field(default_factory=dict)  # label -> its message
    frames: list[tuple[float, list[dict[str, Any]]]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    notifications: list[tuple[str, str]] = field(default_factory=list)  # (title, body)
    closed: bool = False
    # With `watch` set, frames are not kept (a long benchmark would hold millions): only the
    # times of those that moved a scene node whose name starts with it, and of those that
    # added or removed one (`reshaped`).
    watch: str | None = None
    watched: list[float] = field(default_factory=list)
    reshaped: list[float] = field(default_factory=list)
    # With `listen_for` set: (time, whether it holds `listen_for`) for every text of the page
    # (a markdown's content, new or updated) that starts with `listen_in` (every text if '').
    listen_for: str | None = None
    listen_in: str = ""
    heard: list[tuple[float, bool]] = field(default_factory=list)

    async def connect(self) -> None:
        socket_url = self.url.replace("http://", "ws://").replace("https://", "wss://")
        self.socket = await websockets.connect(
            socket_url, max_size=None, subprotocols=[f"viser-v{viser.__version__}"], open_timeout=20
        )
        await self.socket.send(encode(CAMERA))

    async def receive(self, seconds: float) -> None:
        """Record every frame that arrives for `seconds`."""
        try:
            async with asyncio.timeout(seconds):  # one timer, not a task per frame
                while True:
                    self._record(decode_frame(await self.socket.recv()))
        except TimeoutError:
            return
        except websockets.ConnectionClosed as error:
            self.closed = True
            self.errors.append(f"connection closed: {error}")

    def _record(self, batch: list[dict[str, Any]]) -> None:
        if self.watch is None:
            self.frames.append((time.monotonic(), batch))
        else:
            if moves(batch, self.watch):
                self.watched.append(time.monotonic())
            if reshapes(batch, self.watch):
                self.reshaped.append(time.monotonic())
        if self.listen_for is not None:
            for message in batch:
                text = page_text(message)
                if text and text.startswith(self.listen_in):
                    self.heard.append((time.monotonic(), self.listen_for in text))
        for message in batch:
            if message["type"] == "NotificationShowMessage":
                props = message.get("props", {})
                self.notifications.append((props.get("title", ""), props.get("body", "")))
            label = message.get("props", {}).get("label")
            if label is not None and "uuid" in message:
                self.gui[label] = message

    async def wait_for_gui(self, label: str, seconds: float = 30.0) -> dict[str, Any]:
        deadline = time.monotonic() + seconds
        while label not in self.gui and time.monotonic() < deadline and not self.closed:
            await self.receive(0.2)
        if label not in self.gui:
            raise TimeoutError(f"no GUI element {label!r} arrived")
        return self.gui[label]

    async def set(self, label: str, value: Any) -> None:
        """What a page sends when the user changes the control labelled `label`."""
        uuid = (await self.wait_for_gui(label))["uuid"]
        await self.send(messages.GuiUpdateMessage(uuid, {"value": value}))

    async def wait_for_notification(
        self, text: str, seconds: float = 15.0, after: int = 0, title: str | None = None
    ) -> tuple[str, str]:
        """The first notification from index `after` on whose body holds `text` (and whose
        title is `title`, when given)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not self.closed:
            for note in self.notifications[after:]:
                if text in note[1] and title in (None, note[0]):
                    return note
            await self.receive(0.2)
        raise TimeoutError(f"no notification saying {text!r}; got {self.notifications}")

    async def send(self, message: messages.Message) -> None:
        await self.socket.send(encode(message))

    async def send_raw(self, data: bytes | str) -> None:
        await self.socket.send(data)

    def updates_per_second(self, prefix: str, since: float = 0.0) -> float:
        """Frames per second that moved a scene node whose name starts with `prefix`."""
        if self.watch is not None:
            assert prefix.startswith(self.watch), f"this client only watches {self.watch!r}"
            times = [t for t in self.watched if t >= since]
        else:
            times = [t for t, batch in self.frames if t >= since and moves(batch, prefix)]
        if len(times) < 2:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])

    async def close(self) -> None:
        if not self.closed:
            await self.socket.close()
            self.closed = True

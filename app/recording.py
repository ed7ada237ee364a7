"""A few seconds of a view's 3D scene in viser's offline format (`.viser`), for a static page.

viser's own `server.get_scene_serializer()` records the server-level scene only, while the
dashboard's views draw into each browser's scene (`client.scene`) as well as into the
server-level one (the layers a stage's browsers share, `app.playback.stage_layer`). A
recording here is therefore made on the browser's connection and on the server's: it starts
with the view's scene as it stands (every node under the view's root, rebuilt from the scene
handles' current state: its creation message, pose and visibility, parents first), the
server-level scene (the up direction, the shared layers) and the browser's camera, all at
time 0; then every scene message queued to that browser or to all of them for `seconds`,
each stamped with the seconds since the start. Nodes of the other views
(hidden in the same scene) and GUI messages are left out.

The file is what viser's serializer writes, so the static client that `viser-build-client`
builds plays it, opened with `?playbackPath=<file>` (see the README). `read_recording` reads
one back (its header and timed messages) to check what it holds.

This reaches into viser 1.1.1's internals, named here once: a connection's and the server's
`_record_lock` and `_record_handles` (where `get_scene_serializer` registers its serializer),
the scene API's `_handle_from_node_name`, `_owner_id` and lifecycle lock, and a scene node
handle's `_impl` state.
"""

from __future__ import annotations

import copy
import threading
import time
import typing
from collections.abc import Callable, Iterator
from typing import Any

import msgspec.msgpack
import zstandard
from viser import _messages
from viser.infra import StateSerializer

MAX_SECONDS = 60.0


class RecordingError(RuntimeError):
    """A recording that cannot be made (with why, for the browser)."""


def _create_messages() -> dict[type, type]:
    """The creation message of each kind of scene node, by the type of its props."""

    def subclasses(cls: type) -> Iterator[type]:
        for sub in cls.__subclasses__():
            yield sub
            yield from subclasses(sub)

    return {
        typing.get_type_hints(cls)["props"]: cls
        for cls in subclasses(_messages._CreateSceneNodeMessage)
    }


CREATE_MESSAGES = _create_messages()


def in_view(name: str, root: str) -> bool:
    """Whether the node `name` is the view's root, under it, or one of its ancestors."""
    return name == root or name.startswith(root + "/") or root.startswith(name + "/")


def keeps(message: _messages.Message, root: str) -> bool:
    """Whether a message queued to the browser belongs in the recording of the view."""
    if not message.include_in_scene_serialization:
        return False  # the GUI, notifications, file transfers
    if isinstance(message, _messages.RunJavascriptMessage):
        return False  # plotly.js for the plots: no part of the scene
    name = getattr(message, "name", None)
    return not isinstance(name, str) or in_view(name, root)


class TimedSerializer(StateSerializer):
    """viser's serializer, each message stamped with the seconds since `start_clock()` (0
    before it: the scene as it stood)."""

    def __init__(
        self, handler: Any, keep: Callable[[_messages.Message], bool], also: Any = None
    ) -> None:
        """`also`: a second handler it records from (the server's, beside a browser's)."""
        super().__init__(handler, keep)
        self._started: float | None = None
        self._also = also
        self._lock = threading.Lock()  # two handlers' threads: one message at a time

    def start_clock(self) -> None:
        self._started = time.monotonic()

    def _insert_message(self, message: _messages.Message) -> None:
        with self._lock:
            if self._started is not None:
                self._time = max(self._time, time.monotonic() - self._started)
            super()._insert_message(message)

    def finish(self, seconds: float) -> bytes:
        """The file: its duration is at least `seconds`."""
        if self._also is not None:
            with self._also._record_lock:
                if self in self._also._record_handles:
                    self._also._record_handles.remove(self)
        with self._lock:
            self._time = max(self._time, seconds)
        return self.serialize()


def node_messages(scene: Any, root: str) -> list[_messages.Message]:
    """Creation, pose and visibility of every node of `scene` in the view (`in_view`),
    parents first, stamped with the scene's owner (as its live messages are)."""
    owner = scene._owner_id
    handles = [h for name, h in scene._handle_from_node_name.items() if in_view(name, root)]
    out: list[_messages.Message] = []
    for handle in sorted(handles, key=lambda h: h.name.count("/")):
        state = handle._impl
        create = CREATE_MESSAGES.get(type(state.props))
        if create is None or state.removed:
            continue
        pose_and_visibility = (
            create(state.name, copy.copy(state.props)),
            _messages.SetPositionMessage(state.name, tuple(float(x) for x in state.position)),
            _messages.SetOrientationMessage(state.name, tuple(float(x) for x in state.wxyz)),
            _messages.SetSceneNodeVisibilityMessage(state.name, bool(state.visible)),
        )
        for message in pose_and_visibility:
            message.owner = owner  # type: ignore[attr-defined]
        out.extend(pose_and_visibility)
    return out


def camera_messages(client: Any) -> list[_messages.Message]:
    """The browser's camera as it stands."""
    camera = client.camera
    return [
        _messages.SetCameraUpDirectionMessage(tuple(float(x) for x in camera.up_direction)),
        _messages.SetCameraFovMessage(float(camera.fov)),
        _messages.SetCameraLookAtMessage(tuple(float(x) for x in camera.look_at)),
        _messages.SetCameraPositionMessage(tuple(float(x) for x in camera.position)),
    ]


def server_scene_messages(client: Any, root: str) -> list[_messages.Message]:
    """The server-level scene (viser's persistent broadcast messages), as
    `get_scene_serializer` starts its recordings."""
    buffer = client._viser_server._websock_server._broadcast_buffer
    with buffer.buffer_lock:
        messages = list(buffer.message_from_id.values())
    return [message for message in messages if keeps(message, root)]


def start_recording(client: Any, root: str) -> TimedSerializer:
    """Start recording the view whose nodes live under `root` in `client`'s scene."""
    connection = client._websock_connection
    server = client._viser_server._websock_server
    scene = client.scene
    serializer = TimedSerializer(connection, lambda message: keeps(message, root), also=server)
    # The lifecycle lock first (node creation takes it, then the record locks), so that no
    # node is added or removed between the snapshot and the first recorded message.
    with scene._node_lifecycle_lock, connection._record_lock, server._record_lock:
        start = server_scene_messages(client, root) + camera_messages(client)
        for message in start + node_messages(scene, root):
            serializer._insert_message(message)
        connection._record_handles.append(serializer)
        server._record_handles.append(serializer)
        serializer.start_clock()
    return serializer


def has_nodes(scene: Any, root: str) -> bool:
    """Whether the view has drawn anything into the scene."""
    return any(name.startswith(root + "/") for name in list(scene._handle_from_node_name))


def record_scene(
    client: Any, root: str, seconds: float, stop: threading.Event | None = None
) -> bytes:
    """`seconds` of the view's scene in `client`'s browser, as a `.viser` file (blocks for
    as long; `stop` ends it early)."""
    if not 0 < seconds <= MAX_SECONDS:
        raise RecordingError(f"a recording lasts more than 0 and at most {MAX_SECONDS:g} s")
    if not has_nodes(client.scene, root):
        raise RecordingError("this view has nothing in the 3D scene to record")
    serializer = start_recording(client, root)
    (stop or threading.Event()).wait(seconds)
    return serializer.finish(seconds)


def read_recording(data: bytes) -> dict[str, Any]:
    """A `.viser` file's contents: `durationSeconds`, `viserVersion` and `messages`, a list of
    (seconds, message as a dict with its "type"). Arrays stay placeholders."""
    if len(data) < 8:
        raise RecordingError("not a .viser recording: too short")
    inner_size = int.from_bytes(data[:8], "little")
    try:
        inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=inner_size)
    except zstandard.ZstdError as error:
        raise RecordingError(f"not a .viser recording: {error}") from error
    length = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + length])

"""Exports for slides and handouts: a view's data as CSV and JSON, its plot as PNG or SVG, its
3D scene as a PNG or a few seconds of it as a `.viser` recording.

Every view gets an "Export" folder (`ExportPanel`, added by `app.views.base.View`). A view
supplies its data through one method, `export_table()`, returning a `Table`: named columns and
one row per cell, point or lane of what it shows. The JSON file holds the same rows with a
header: the view, its title, its settings (`current_settings()`), the code version and when.
Plots are exported by plotly itself: the plot's download button (the camera in its mode bar)
saves the format chosen here. A 3D scene is exported as the browser renders it
(`client.get_render`); it has no vector form, so there is no SVG of it.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import io
import json
import logging
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from app.recording import RecordingError, has_nodes, record_scene
from tl_core.time_limits import Switches

log = logging.getLogger(__name__)

PLOT_FORMATS = ("PNG", "SVG")
PNG_SCALE = 2  # plotly renders the PNG at twice the plot's size: sharp on a projector
RENDER_TIMEOUT = 15.0
RECORD_SECONDS = (1, 30, 5)  # min, max, default
RECORDINGS_FOLDER = "recordings"  # under the data dir


@dataclass(frozen=True)
class Table:
    """A view's data: named columns and rows of plain values (None where there is none)."""

    columns: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]

    def __post_init__(self) -> None:
        for index, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise ValueError(
                    f"row {index} has {len(row)} values for {len(self.columns)} columns"
                )

    @classmethod
    def of(cls, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> Table:
        return cls(tuple(columns), tuple(tuple(plain(value) for value in row) for row in rows))

    def records(self) -> list[dict[str, Any]]:
        return [dict(zip(self.columns, row, strict=True)) for row in self.rows]


def plain(value: Any) -> Any:
    """A value as CSV and JSON hold it: numpy scalars as Python ones, NaN as None."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def csv_bytes(table: Table) -> bytes:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(table.columns)
    for row in table.rows:
        writer.writerow("" if value is None else value for value in row)
    return out.getvalue().encode("utf-8")


@functools.cache
def code_version() -> dict[str, str]:
    from tl_core.shipped import code_version as measured

    return measured()


def json_bytes(table: Table, header: dict[str, Any]) -> bytes:
    document = {**header, "columns": list(table.columns), "rows": table.records()}
    return json.dumps(document, indent=1, allow_nan=False, default=str).encode("utf-8")


def agent_part(settings: dict[str, Any]) -> str:
    """The file names' agent: "all" while the variants are compared (or a view has none)."""
    if not settings or settings.get("compare", True):
        return "all"
    return Switches(bool(settings.get("ta")), bool(settings.get("peb"))).name.replace("+", "-")


# -- the folder in each view's panel -------------------------------------------------------------


class Exportable(Protocol):
    """What the Export folder needs from a view (`app.views.base.View` has it all; a view
    without a plot or a scene has no `plot_window` or `root`)."""

    id: str
    title: str
    session: Any  # its `client` is the browser's
    gui: Any

    def current_settings(self) -> dict[str, Any]: ...

    def export_table(self) -> Table: ...


class ExportPanel:
    """The "Export" folder (added where the caller's GUI context is): the data as CSV or
    JSON, the plot's download format, the scene as a PNG and a recording of it. `sync()`
    shows the plot and scene controls once the view has a plot or scene nodes."""

    def __init__(self, view: Exportable) -> None:
        self.view = view
        self.client = view.session.client
        gui = view.gui
        self.folder = gui.add_folder("Export", expand_by_default=False)
        with self.folder:
            self.data_buttons = gui.add_button_group(
                "Data", ("CSV", "JSON"), hint="What the view shows, as a table of rows"
            )
            self.plot_format = gui.add_dropdown(
                "Plot download",
                PLOT_FORMATS,
                initial_value=PLOT_FORMATS[0],
                hint="What the plot's download button (the camera over the plot) saves",
                visible=False,
            )
            self.scene_button = gui.add_button(
                "Scene image (PNG)",
                hint="The 3D scene as this browser renders it. There is no SVG of a 3D "
                "scene: it has no vector form.",
                visible=False,
            )
            low, high, initial = RECORD_SECONDS
            self.record_seconds = gui.add_slider(
                "Recording (s)", low, high, 1, initial, visible=False
            )
            self.record_button = gui.add_button(
                "Record the scene (.viser)",
                hint="A few seconds of the 3D scene for a static page (see the README)",
                visible=False,
            )
        self.data_buttons.on_click(lambda event: self.send_data(event.target.value))
        self.plot_format.on_update(lambda _event: self.sync())
        self.scene_button.on_click(lambda _event: self.send_scene_image())
        self.record_button.on_click(lambda _event: self.start_recording())
        self._recording = False

    # -- which controls apply ---------------------------------------------------------------

    def stem(self) -> str:
        return f"{self.view.id}-{agent_part(self.view.current_settings())}"

    def sync(self) -> None:
        """Show the controls the view has something for; set the plot's download button."""
        window = getattr(self.view, "plot_window", None)
        self.plot_format.visible = window is not None
        if window is not None:
            chosen = str(self.plot_format.value)
            window.set_download((chosen if chosen in PLOT_FORMATS else "PNG").lower(), self.stem())
        scene, root = getattr(self.view, "scene", None), getattr(self.view, "root", None)
        has_scene = scene is not None and root is not None and has_nodes(scene, root)
        for control in (self.scene_button, self.record_seconds, self.record_button):
            control.visible = has_scene

    # -- data ---------------------------------------------------------------------------------

    def header(self) -> dict[str, Any]:
        return {
            "view": self.view.id,
            "title": self.view.title,
            "settings": self.view.current_settings(),
            "code_version": code_version(),
            "exported_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }

    def send_data(self, which: str) -> None:
        try:
            table = self.view.export_table()
            if which == "CSV":
                content, suffix = csv_bytes(table), "csv"
            else:
                content, suffix = json_bytes(table, self.header()), "json"
        except Exception as error:  # an export must never take the page down
            log.exception("cannot export %s", self.view.id)
            self.notify("Cannot export the data", f"{type(error).__name__}: {error}")
            return
        self.send(f"{self.stem()}.{suffix}", content)

    # -- the scene ------------------------------------------------------------------------------

    def send_scene_image(self) -> None:
        try:
            content = scene_png(self.client)
        except Exception as error:  # no canvas size yet, a timeout, a browser gone
            log.warning("cannot render the scene of %s: %s", self.view.id, error)
            self.notify("Cannot render the scene", f"{type(error).__name__}: {error}")
            return
        self.send(f"{self.stem()}-scene.png", content)

    def start_recording(self) -> None:
        if self._recording:
            self.notify("Already recording", "wait until this recording is sent")
            return
        value = self.record_seconds.value
        low, high, _ = RECORD_SECONDS
        if not isinstance(value, int | float) or not low <= value <= high:
            self.notify("Bad value", f"the recording lasts {low} to {high} s")
            return
        self._recording = True
        self.record_button.disabled = True
        self.record_button.label = f"Recording {value:g} s…"
        threading.Thread(
            target=self._record,
            args=(float(value),),
            name=f"{self.view.id}-recording",
            daemon=True,
        ).start()

    def _record(self, seconds: float) -> None:
        try:
            name = f"{self.stem()}-{time.strftime('%Y%m%d-%H%M%S')}.viser"
            content = record_scene(self.client, str(getattr(self.view, "root", "")), seconds)
            path = save_recording(name, content)
            self.send(name, content)
            self.notify("Recording saved", f"{path} (open it with ?playbackPath=, see README)")
        except RecordingError as error:
            self.notify("Cannot record the scene", str(error))
        except Exception as error:
            log.exception("recording %s failed", self.view.id)
            self.notify("Cannot record the scene", f"{type(error).__name__}: {error}")
        finally:
            self._recording = False
            with contextlib.suppress(Exception):  # the browser may have gone
                self.record_button.label = "Record the scene (.viser)"
                self.record_button.disabled = False

    # -- to the browser -----------------------------------------------------------------------

    def send(self, filename: str, content: bytes) -> None:
        with contextlib.suppress(Exception):  # the browser may have gone
            self.client.send_file_download(filename, content, save_immediately=True)

    def notify(self, title: str, body: str) -> None:
        with contextlib.suppress(Exception):
            self.client.add_notification(title, body, auto_close_seconds=8.0)


def scene_png(client: Any) -> bytes:
    """The browser's render of its 3D scene at the canvas's size, as a PNG on white."""
    import imageio.v3 as iio

    width, height = int(client.camera.image_width), int(client.camera.image_height)
    if width <= 0 or height <= 0:
        raise ValueError("the browser has not reported its canvas size yet")
    rgba = client.get_render(height, width, transport_format="png", timeout=RENDER_TIMEOUT)
    return iio.imwrite("<bytes>", on_white(rgba), extension=".png")


def on_white(image: np.ndarray) -> np.ndarray:
    """An RGB(A) image over a white background, as RGB bytes (the render's background is
    transparent)."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[-1] not in (3, 4):
        raise ValueError(f"the render is not an RGB(A) image: shape {image.shape}")
    if image.shape[-1] == 3:
        return image.astype(np.uint8)
    rgb, alpha = image[..., :3].astype(float), image[..., 3:].astype(float) / 255.0
    return np.round(rgb * alpha + 255.0 * (1.0 - alpha)).astype(np.uint8)


def save_recording(name: str, content: bytes):
    from tl_core.paths import data_dir

    folder = data_dir() / RECORDINGS_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_bytes(content)
    return path

"""A view's plot in a window of its own, floating over the canvas, that one click enlarges.

viser's side panel is at most "large" (about 350 px of plot), too narrow to read from the
back of a room. A floating viser panel over the canvas holds the plot instead: compact in the
canvas's lower-left corner while the scene plays, or, with one click on "Enlarge the plot",
at least `LARGE_WIDTH` px wide with labels of at least 12 px. The scene and its controls
stay where they are (the side panel is untouched; the window can be dragged, resized or
minimised), and plotly keeps its own hover and export. The price: the large window hides
part of the scene while it is open. Drawing the plot into the scene instead would cost a
server-side rendering per update and lose plotly's interaction; a wider side panel would
shrink the canvas for every view.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from app.framing import Cover

COMPACT_WIDTH = 440
LARGE_WIDTH = 680  # at least 640 px of plot inside the window's padding
MARGIN = 16
TAB_BAR, PADDING = 44, 14  # px: the window's tab bar, and its padding around the plots
ENLARGE, SHRINK = "Enlarge the plot", "Shrink the plot"


def plot_config(image_format: str, filename: str) -> dict[str, Any]:
    """Plotly's config for a plot whose mode bar is always shown, with its download button
    alone (more buttons would cover the plot's title; dragging still zooms and a double
    click resets), saving `image_format` ("png" at twice the plot's size, or "svg")."""
    if image_format not in ("png", "svg"):
        raise ValueError(f"a plot downloads as png or svg, not {image_format!r}")
    options = {
        "format": image_format,
        "filename": filename,
        "scale": 2 if image_format == "png" else 1,
    }
    return {
        "displayModeBar": True,
        "displaylogo": False,
        "modeBarButtons": [["toImage"]],
        "toImageButtonOptions": options,
    }


def configure(plot: Any, config: dict[str, Any]) -> None:
    """Give a shown plot this config and send it again with it (viser 1.1.1 takes a config
    only in `add_plotly`; its handle merges `_config` into every figure it sends)."""
    if plot._config != config:
        plot._config = config
        plot.figure = plot.figure


class PlotWindow:
    """The window (`gui.add_panel`) and its size button (added where the caller's GUI
    context is). Put the plot in it with `with window.tab:`; `aspects` (height / width of
    the plot) are the compact and the large one."""

    def __init__(
        self, gui: Any, title: str, large: bool = False, order: float | None = None
    ) -> None:
        self.panel = gui.add_panel(visible=False)
        self.tab = self.panel.add_tab(title)
        self.large = large
        self.plots: list[tuple[Any, tuple[float, float]]] = []
        self.on_resize: Callable[[], None] | None = None  # after the window changed size
        self.download = plot_config("png", title)  # the mode bar's download button
        self.button = gui.add_button(SHRINK if large else ENLARGE, order=order)
        self.button.on_click(lambda _event: self.set_large(not self.large))
        self.place()

    def hold(self, plot: Any, aspects: tuple[float, float]) -> Any:
        """Size `plot` (made inside `tab`) with the window; returns it."""
        self.plots = [(p, a) for p, a in self.plots if p is not plot] + [(plot, aspects)]
        plot.aspect = aspects[self.large]
        configure(plot, self.download)
        return plot

    def set_download(self, image_format: str, filename: str) -> None:
        """What the plots' download button saves: "png" or "svg", as `filename`."""
        config = plot_config(image_format, filename)
        if config != self.download:
            self.download = config
            for plot, _ in self.plots:
                configure(plot, config)

    def set_large(self, large: bool) -> None:
        self.large = large
        self.button.label = SHRINK if large else ENLARGE
        for plot, aspects in self.plots:
            plot.aspect = aspects[large]
        self.place()
        if self.on_resize is not None:
            self.on_resize()

    def place(self) -> None:
        width = LARGE_WIDTH if self.large else COMPACT_WIDTH
        self.panel.float(x=MARGIN, y=-MARGIN, width=width)

    def set_visible(self, visible: bool) -> None:
        self.panel.visible = visible

    def cover(self) -> Cover:
        """Where the window lies over the canvas, for the camera to keep the scene clear of
        it (its tab bar, its plots at their aspects, its padding)."""
        width = LARGE_WIDTH if self.large else COMPACT_WIDTH
        inner = width - 2 * PADDING
        plots = sum(inner * aspects[self.large] for _, aspects in self.plots)
        return Cover("bottom-left", width, TAB_BAR + plots + 2 * PADDING, MARGIN)

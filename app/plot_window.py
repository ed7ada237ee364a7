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

from typing import Any

COMPACT_WIDTH = 440
LARGE_WIDTH = 680  # at least 640 px of plot inside the window's padding
MARGIN = 16
ENLARGE, SHRINK = "Enlarge the plot", "Shrink the plot"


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
        self.button = gui.add_button(SHRINK if large else ENLARGE, order=order)
        self.button.on_click(lambda _event: self.set_large(not self.large))
        self.place()

    def hold(self, plot: Any, aspects: tuple[float, float]) -> Any:
        """Size `plot` (made inside `tab`) with the window; returns it."""
        self.plots = [(p, a) for p, a in self.plots if p is not plot] + [(plot, aspects)]
        plot.aspect = aspects[self.large]
        return plot

    def set_large(self, large: bool) -> None:
        self.large = large
        self.button.label = SHRINK if large else ENLARGE
        for plot, aspects in self.plots:
            plot.aspect = aspects[large]
        self.place()

    def place(self) -> None:
        width = LARGE_WIDTH if self.large else COMPACT_WIDTH
        self.panel.float(x=MARGIN, y=-MARGIN, width=width)

    def set_visible(self, visible: bool) -> None:
        self.panel.visible = visible

"""One grid of the Two-Goal Gridworld scene: tiles coloured by value, the value on each,
greedy arrows, a title, and the agent that plays on it."""

from __future__ import annotations

import numpy as np

from app.colors import value_colors
from app.framing import box as box_corners
from app.framing import labels_of
from app.scenes.meshes import box

ARROW = {"up": (0, 1), "down": (0, -1), "left": (-1, 0), "right": (1, 0)}


class GridDrawing:
    """One grid in the scene: coloured tiles, the value on each, greedy arrows, a title and an
    agent marker. Cell (r, c) sits at x = c, y = -r (row 0 at the top)."""

    def __init__(self, scene, name: str, model, origin: tuple[float, float]) -> None:
        self.scene, self.name, self.model = scene, name, model
        rows, cols = model.grid_shape
        self.origin = np.array([origin[0], origin[1], 0.0])
        cells = [(r, c) for r in range(rows) for c in range(cols)]
        self.centres = np.array([[c, -r, 0.0] for r, c in cells]) + self.origin
        tile = box(0.94, 0.94, 0.08)
        self.tiles = scene.add_batched_meshes_simple(
            f"{name}/tiles",
            vertices=tile[0],
            faces=tile[1],
            batched_wxyzs=np.tile([1.0, 0, 0, 0], (len(cells), 1)),
            batched_positions=self.centres - [0, 0, 0.04],
            batched_colors=np.full((len(cells), 3), 200, dtype=np.uint8),
            lod="off",
        )
        self.labels = [
            scene.add_label(
                f"{name}/value{s}",
                "",
                position=tuple(p + np.array([0, 0.1, 0.06])),
                anchor="center-center",
                font_screen_scale=0.8,
            )
            for s, p in enumerate(self.centres)
        ]
        self.title = scene.add_label(
            f"{name}/title",
            "",
            anchor="bottom-center",
            position=tuple(self.origin + np.array([(cols - 1) / 2, 0.8, 0])),
        )
        self.arrows = None
        self.agent = scene.add_icosphere(
            f"{name}/agent",
            radius=0.16,
            color=(220, 40, 40),
            position=tuple(self.centres[0] + [0, -0.25, 0.2]),
        )
        self.state, self.elapsed = 0, 0

    def framed(self) -> tuple[np.ndarray, tuple]:
        """What the camera must show of the grid: its tiles and title."""
        rows, cols = self.model.grid_shape
        low = np.add(self.origin, (-0.5, -(rows - 1) - 0.5, 0.0))
        high = np.add(self.origin, (cols - 0.5, 0.5, 0.1))
        return box_corners(low, high), labels_of([self.title])

    def paint(
        self,
        title: str,
        values: np.ndarray | None,
        policy: list[str] | None,
        exact_values: np.ndarray | None,
    ) -> None:
        model = self.model
        self.title.text = title
        if values is None:
            for label in self.labels:
                label.text = "…"
            return
        shown = np.where(model.terminal, 0.0, values)
        colors = value_colors(shown, low=-3.0, high=50.0)
        colors[model.terminal] = [
            (240, 190, 40) if model.rewards[:, :, s].max() > 30 else (90, 190, 90)
            for s in np.flatnonzero(model.terminal)
        ]
        self.tiles.batched_colors = colors
        for s, label in enumerate(self.labels):
            if model.terminal[s]:
                label.text = f"+{model.rewards[:, :, s].max() + 1:.0f}"
            elif exact_values is not None:
                label.text = f"{values[s]:.1f}\n({exact_values[s]:.1f})"
            else:
                label.text = f"{values[s]:.1f}"
        segments = []
        for s, action in enumerate(policy or []):
            if action in ARROW and not model.terminal[s]:
                dx, dy = ARROW[action]
                start = self.centres[s] + [-0.18 * dx, -0.18 * dy - 0.2, 0.07]
                segments.append([start, start + np.array([0.36 * dx, 0.36 * dy, 0])])
        if self.arrows is not None:
            self.arrows.remove()
            self.arrows = None
        if segments:
            self.arrows = self.scene.add_arrows(
                f"{self.name}/arrows",
                np.array(segments, dtype=np.float32),
                (30, 30, 30),
                shaft_radius=0.025,
                head_radius=0.06,
                head_length=0.1,
            )

    def move_agent(self) -> None:
        self.agent.position = tuple(self.centres[self.state] + [0, -0.25, 0.2])

    def set_visible(self, visible: bool) -> None:
        for handle in (self.tiles, self.title, self.agent, *self.labels):
            handle.visible = visible
        if self.arrows is not None:
            self.arrows.visible = visible

    def remove(self) -> None:
        for handle in (self.tiles, self.title, self.agent, *self.labels):
            handle.remove()
        if self.arrows is not None:
            self.arrows.remove()

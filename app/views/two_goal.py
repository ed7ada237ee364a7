"""The Two-Goal Gridworld (the paper's Fig. 1): values, greedy policies and an agent playing.

Compare lays the three agents side by side: the standard agent's values leak from cells that
are out of reach (49 and 19 beside the goals, then 2/3 of that further out), the time-aware
agent stays put when no goal can be reached in the time left, and the PEB agent heads for the
50 goal from everywhere. "Show the exact solution" writes the dynamic-programming answer under
each learned value: the aliased fixed point for the standard agent, backward induction for TA,
value iteration for PEB.
"""

from __future__ import annotations

import functools
import threading

import numpy as np

from app.colors import value_colors
from app.views import view_title
from app.views.base import View
from tl_core import exact
from tl_core.envs.two_goal_gridworld import two_goal_model
from tl_core.time_limits import Switches, remaining_steps

ARROW = {"up": (0, 1), "down": (0, -1), "left": (-1, 0), "right": (1, 0)}
GRID_GAP = 1.5
STEP_SECONDS = 0.6


@functools.lru_cache(maxsize=32)
def exact_tables(switches: Switches, time_limit: int, gamma: float) -> np.ndarray:
    """Q[tau, s, a] (TA) or Q[s, a]: what each agent should converge to."""
    model = two_goal_model()
    if switches.time_aware:
        return exact.backward_induction(model, time_limit, gamma)
    if switches.peb:
        return exact.value_iteration(model, min(gamma, 0.999))
    return exact.time_unaware_fixed_point(model, exact.uniform_policy(model), time_limit, gamma)


class GridDrawing:
    """One grid in the scene: coloured tiles, the value on each, greedy arrows, a title and an
    agent marker. Cell (r, c) sits at x = c, y = -r (row 0 at the top)."""

    def __init__(self, scene, name: str, model, origin: tuple[float, float]) -> None:
        self.scene, self.name, self.model = scene, name, model
        rows, cols = model.grid_shape
        self.origin = np.array([origin[0], origin[1], 0.0])
        cells = [(r, c) for r in range(rows) for c in range(cols)]
        self.centres = np.array([[c, -r, 0.0] for r, c in cells]) + self.origin
        box = _box(0.94, 0.94, 0.08)
        self.tiles = scene.add_batched_meshes_simple(
            f"{name}/tiles",
            vertices=box[0],
            faces=box[1],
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

    def remove(self) -> None:
        for handle in (self.tiles, self.title, self.agent, *self.labels):
            handle.remove()
        if self.arrows is not None:
            self.arrows.remove()


def _box(x: float, y: float, z: float):
    import trimesh

    mesh = trimesh.creation.box(extents=(x, y, z))
    return mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32)


class TwoGoalView(View):
    id = "two-goal"
    title = view_title("two-goal")
    preset = "two-goal-gridworld"
    time_limit_range = (1, 8)
    summary = (
        "Tabular Q-learning with random actions, T=3, γ=0.99. Colour and number: the "
        "greedy value of each cell; arrows: the greedy action (none: stay)."
    )

    def build(self) -> None:
        gui = self.gui
        limit = int(self.config.time_limit)
        self.remaining = gui.add_slider("Remaining time (TA grid)", 1, limit, 1, limit)
        self.exact_box = gui.add_checkbox("Show the exact solution", False)
        self.play_box = gui.add_checkbox("Play episodes", True)
        for control in (self.remaining, self.exact_box):
            control.on_update(lambda _event: self._redraw())
        self.model = two_goal_model()
        self.grids: dict[Switches, GridDrawing] = {}
        self._rng = np.random.default_rng(0)
        self._animation = threading.Event()
        self._player = threading.Thread(target=self._play, daemon=True)
        self._player.start()

    def on_settings(self) -> None:
        with self.lock:
            variants = self.variants()
            if list(self.grids) != variants:  # a new layout: grids are placed by their order
                for grid in self.grids.values():
                    grid.remove()
                self.grids = {}
            width = self.model.grid_shape[1] + GRID_GAP
            for index, variant in enumerate(variants):
                if variant not in self.grids:
                    self.grids[variant] = GridDrawing(
                        self.scene, f"{self.root}/{variant.label}", self.model, (index * width, 0.0)
                    )
                    self.grids[variant].agent.visible = self.visible
            limit = int(self.config.time_limit)
            self.remaining.max = limit
            if self.remaining.value > limit:
                self.remaining.value = limit
        if self.visible:
            self._aim()

    def tables(self, label: str) -> np.ndarray | None:
        """The seed-averaged table of one variant, in the shapes of `tl_core.exact`."""
        runs = self.snapshots(label)
        if not runs:
            return None
        return np.mean([np.asarray(run.arrays["q"]) for run in runs], axis=0)

    def redraw(self) -> None:
        limit, gamma = int(self.config.time_limit), float(self.config.gamma)
        tau = int(min(self.remaining.value, limit))
        for switches, grid in self.grids.items():
            q = self.tables(switches.label)
            time_aware = switches.time_aware
            title = f"{switches.label} (remaining time {tau})" if time_aware else switches.label
            if q is not None and time_aware:
                q = q[tau]
            values = None if q is None else q.max(-1)
            policy = None if q is None else [self.model.action_names[a] for a in q.argmax(-1)]
            exact_values = None
            if self.exact_box.value:
                solution = exact_tables(switches, limit, gamma)
                exact_values = (solution[tau] if time_aware else solution).max(-1)
            grid.paint(title, values, policy, exact_values)

    # -- an agent playing greedy episodes on each grid ------------------------------------------

    def _play(self) -> None:
        while not self.closed:
            if self._animation.wait(STEP_SECONDS) or self.closed:
                return
            if not (self.visible and self.play_box.value):
                continue
            with self.lock:
                for switches, grid in self.grids.items():
                    self._step_agent(switches, grid)

    def _step_agent(self, switches: Switches, grid: GridDrawing) -> None:
        model, limit = self.model, int(self.config.time_limit)
        q = self.tables(switches.label)
        if q is None:
            return
        if grid.elapsed >= limit or model.terminal[grid.state]:
            starts = np.flatnonzero(model.start)
            grid.state, grid.elapsed = int(self._rng.choice(starts)), 0
        else:
            table = q[remaining_steps(grid.elapsed, limit)] if switches.time_aware else q
            action = int(table[grid.state].argmax())
            grid.state = int(model.transitions[grid.state, action].argmax())
            grid.elapsed += 1
        grid.move_agent()

    def on_visibility(self, visible: bool) -> None:
        with self.lock:
            for grid in self.grids.values():
                for handle in (grid.tiles, grid.title, grid.agent, *grid.labels):
                    handle.visible = visible
                if grid.arrows is not None:
                    grid.arrows.visible = visible
        if visible:
            self._aim()

    def _aim(self) -> None:
        rows, cols = self.model.grid_shape
        width = len(self.grids or self.variants()) * (cols + GRID_GAP) - GRID_GAP
        centre = ((width - 1) / 2, -(rows - 1) / 2, 0.0)
        distance = 2.0 + width * 0.75
        self.session.look_at(centre, (centre[0], centre[1] - 0.55 * distance, 0.9 * distance))

    def close(self) -> None:
        super().close()
        self._animation.set()

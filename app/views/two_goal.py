"""The Two-Goal Gridworld (the paper's Fig. 1): values, greedy policies and an agent playing.

Compare lays the three agents side by side: the standard agent's values leak from cells that
are out of reach (49 and 19 beside the goals, then 2/3 of that further out), the time-aware
agent stays put when no goal can be reached in the time left, and the PEB agent heads for the
50 goal from everywhere. "Show the exact solution" writes the dynamic-programming answer under
each learned value: the aliased fixed point for the standard agent, backward induction for TA,
value iteration for PEB.
"""

from __future__ import annotations

import numpy as np

from app.exports import Table
from app.framing import framed_shot
from app.scenes.two_goal_grid import GridDrawing
from app.views import view_title
from app.views.base import View
from tl_core.analysis.two_goal import exact_q
from tl_core.envs.two_goal_gridworld import two_goal_model
from tl_core.time_limits import Switches, remaining_steps

GRID_GAP = 1.5
STEP_SECONDS = 0.6
VIEW_ANGLE = (58.0, 0.0)  # the camera's elevation and azimuth, degrees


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
        # One step per frame: the agent jumps from cell to cell, nothing moves in between.
        self.start_ticker(self.play_box, STEP_SECONDS, on_step=self._step_agents)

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
                solution = exact_q(switches, limit, gamma)
                exact_values = (solution[tau] if time_aware else solution).max(-1)
            grid.paint(title, values, policy, exact_values)

    # -- an agent playing greedy episodes on each grid ------------------------------------------

    def _step_agents(self, _now: float) -> None:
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
                grid.set_visible(visible)
        if visible:
            self._aim()

    def _aim(self) -> None:
        self.session.frame(framed_shot(self.grids.values(), VIEW_ANGLE))

    def export_table(self) -> Table:
        """Each grid's cells as drawn: the seed-averaged greedy value and action (none in a
        goal), and the exact value beside them; the time-aware grid at the remaining time
        shown."""
        limit, gamma = int(self.config.time_limit), float(self.config.gamma)
        tau = int(min(self.remaining.value, limit))
        model, (_, cols) = self.model, self.model.grid_shape
        rows = []
        for switches in self.grids:
            q, exact = self.tables(switches.label), exact_q(switches, limit, gamma)
            if switches.time_aware:
                q, exact = (None if q is None else q[tau]), exact[tau]
            seeds = len(self.snapshots(switches.label))
            for state in range(model.n_states):
                learned = q is not None and not model.terminal[state]
                rows.append(
                    (
                        switches.label,
                        seeds,
                        tau if switches.time_aware else None,
                        state,
                        *divmod(state, cols),
                        bool(model.terminal[state]),
                        q[state].max() if learned else None,
                        model.action_names[q[state].argmax()] if learned else None,
                        None if model.terminal[state] else exact[state].max(),
                    )
                )
        columns = ("agent", "seeds", "remaining_time", "cell", "row", "column", "goal")
        return Table.of((*columns, "value", "greedy_action", "exact_value"), rows)

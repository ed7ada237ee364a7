"""The Two-Goal Gridworld (the paper's Fig. 1): values, greedy policies and an agent playing.

Compare lays the three agents side by side: the standard agent's values leak from cells that
are out of reach (49 and 19 beside the goals, then 2/3 of that further out), the time-aware
agent stays put when no goal can be reached in the time left, and the PEB agent heads for the
50 goal from everywhere. "Show the exact solution" writes the dynamic-programming answer under
each learned value: the aliased fixed point for the standard agent, backward induction for TA,
value iteration for PEB, the best stochastic stationary policy for REINFORCE (the "Learner"
dropdown; its values are those of its policy with the remaining time shown). The behaviour ε
slider recomputes the standard agent's fixed point under an ε-greedy behaviour: which cells an
episode reaches at its last step, and so the termination the agent perceives, depends on it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from app.exports import Table
from app.framing import framed_shot
from app.scenes.two_goal_grid import GridDrawing
from app.views import view_title
from app.views.base import View
from app.views.learners import LearnerChoice, LearnerVariant, policies
from tl_core import exact
from tl_core.analysis.two_goal import exact_q
from tl_core.envs.two_goal_gridworld import two_goal_model
from tl_core.time_limits import remaining_steps

GRID_GAP = 1.5
STEP_SECONDS = 0.6
VIEW_ANGLE = (58.0, 0.0)  # the camera's elevation and azimuth, degrees
RANDOM_BEHAVIOUR = 1.0  # the presets' behaviour, epsilon = 1: uniformly random actions
EPSILON_LABEL = "Behaviour ε (exact fixed point)"


@functools.lru_cache(maxsize=64)
def standard_fixed_point(time_limit: int, gamma: float, epsilon: float) -> np.ndarray:
    """Q[s, a] of the standard agent under an epsilon-greedy behaviour around the greedy
    policy of its random-action fixed point (`exact.epsilon_greedy_fixed_point`)."""
    model = two_goal_model()
    q = exact.epsilon_greedy_fixed_point(model, time_limit, gamma, epsilon).q
    q.setflags(write=False)
    return q


@functools.lru_cache(maxsize=16)
def best_stationary_values(time_limit: int, gamma: float) -> np.ndarray:
    """V[tau, s] of the best stochastic time-unaware policy (`exact.best_stationary_policy`)."""
    values = exact.best_stationary_policy(two_goal_model(), time_limit, gamma).values
    values.setflags(write=False)
    return values


@dataclass(frozen=True)
class GridContents:
    """What one grid shows: per cell the value and the (most probable) action, and the exact
    value beside them."""

    title: str
    values: np.ndarray | None
    actions: np.ndarray | None  # action indices
    exact_values: np.ndarray
    seeds: int


class TwoGoalView(LearnerChoice, View):
    id = "two-goal"
    title = view_title("two-goal")
    preset = "two-goal-gridworld"
    reinforce_preset = "two-goal-gridworld-reinforce"
    time_limit_range = (1, 8)
    summary = (
        "Tabular Q-learning with random actions, T=3, γ=0.99. Colour and number: the "
        "greedy value of each cell; arrows: the greedy action (none: stay). REINFORCE: the "
        "value of its stochastic policy with the remaining time shown, and its most likely "
        "action."
    )

    def build(self) -> None:
        gui = self.gui
        limit = int(self.config.time_limit)
        self.add_learner_menu()
        self.remaining = gui.add_slider("Remaining time (TA grid)", 1, limit, 1, limit)
        self.exact_box = gui.add_checkbox("Show the exact solution", False)
        self.epsilon = gui.add_slider(
            EPSILON_LABEL,
            0.0,
            1.0,
            0.05,
            RANDOM_BEHAVIOUR,
            hint="The standard agent's exact values if its behaviour were ε-greedy around its "
            "greedy policy (1: random actions, how it trains): the behaviour decides how "
            "often each cell is seen at the last step, so the perceived termination",
        )
        self.play_box = gui.add_checkbox("Play episodes", True)
        for control in (self.remaining, self.exact_box):
            control.on_update(lambda _event: self._redraw())
        self.epsilon.on_update(lambda _event: self._show_epsilon())
        self.model = two_goal_model()
        self.grids: dict[LearnerVariant, GridDrawing] = {}
        self._rng = np.random.default_rng(0)
        # One step per frame: the agent jumps from cell to cell, nothing moves in between.
        self.start_ticker(self.play_box, STEP_SECONDS, on_step=self._step_agents)

    def _show_epsilon(self) -> None:
        self.exact_box.value = True  # the slider changes the exact values: show them
        self._redraw()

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
        """The seed-averaged table of one variant, in the shapes of `tl_core.exact`: Q-values
        for Q-learning, action probabilities for REINFORCE."""
        runs = self.snapshots(label)
        if not runs:
            return None
        tables = [np.asarray(run.arrays["q"]) for run in runs]
        if any(variant.label == label and variant.is_reinforce for variant in self.grids):
            return policies(tables).mean(0)
        return np.mean(tables, axis=0)

    def behaviour_epsilon(self) -> float:
        return round(float(np.clip(self.epsilon.value, 0.0, 1.0)), 4)

    def exact_values(self, variant: LearnerVariant, tau: int) -> np.ndarray:
        """The exact answer each grid is compared with, per cell: the aliased fixed point
        under the chosen behaviour (standard Q-learning), backward induction (TA), value
        iteration (PEB), the best stochastic stationary policy (REINFORCE)."""
        limit, gamma = int(self.config.time_limit), float(self.config.gamma)
        if variant.time_aware:
            return exact_q(variant.switches, limit, gamma)[tau].max(-1)
        if variant.is_reinforce:
            return best_stationary_values(limit, gamma)[tau]
        if variant.peb:
            return exact_q(variant.switches, limit, gamma).max(-1)
        return standard_fixed_point(limit, gamma, self.behaviour_epsilon()).max(-1)

    def contents(self, variant: LearnerVariant) -> GridContents:
        limit, gamma = int(self.config.time_limit), float(self.config.gamma)
        tau = int(min(self.remaining.value, limit))
        runs = self.snapshots(variant.label)
        title = variant.label
        if variant.is_reinforce:  # two lines: the grids' titles must not run into each other
            title = f"{variant.label}\nremaining time {tau}"
        elif variant.time_aware:
            title = f"{variant.label} (remaining time {tau})"
        values = actions = None
        if runs and variant.is_reinforce:
            per_seed = policies([np.asarray(run.arrays["q"]) for run in runs])
            value_by_time = exact.evaluate_policy(
                self.model, per_seed, limit, gamma, time_aware=variant.time_aware
            )
            values = value_by_time[:, tau].mean(0)
            mean_policy = per_seed.mean(0)
            actions = (mean_policy[tau] if variant.time_aware else mean_policy).argmax(-1)
        elif runs:
            q = np.mean([np.asarray(run.arrays["q"]) for run in runs], axis=0)
            q = q[tau] if variant.time_aware else q
            values, actions = q.max(-1), q.argmax(-1)
        return GridContents(title, values, actions, self.exact_values(variant, tau), len(runs))

    def redraw(self) -> None:
        for variant, grid in self.grids.items():
            shown = self.contents(variant)
            names = None
            if shown.actions is not None:
                names = [self.model.action_names[a] for a in shown.actions]
            exact_values = shown.exact_values if self.exact_box.value else None
            grid.paint(shown.title, shown.values, names, exact_values)

    # -- an agent playing greedy episodes on each grid ------------------------------------------

    def _step_agents(self, _now: float) -> None:
        for switches, grid in self.grids.items():
            self._step_agent(switches, grid)

    def _step_agent(self, variant: LearnerVariant, grid: GridDrawing) -> None:
        model, limit = self.model, int(self.config.time_limit)
        table = self.tables(variant.label)
        if table is None:
            return
        if grid.elapsed >= limit or model.terminal[grid.state]:
            starts = np.flatnonzero(model.start)
            grid.state, grid.elapsed = int(self._rng.choice(starts)), 0
        else:
            if variant.time_aware:
                table = table[remaining_steps(grid.elapsed, limit)]
            if variant.is_reinforce:  # its own actions: drawn from its policy
                action = int(self._rng.choice(model.n_actions, p=table[grid.state]))
            else:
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
        """Each grid's cells as drawn: the seed-averaged value and (most likely) action (none
        in a goal), and the exact value beside them; grids that depend on the remaining time
        at the remaining time shown; the standard agent's exact values under the behaviour ε
        chosen."""
        limit = int(self.config.time_limit)
        tau = int(min(self.remaining.value, limit))
        model, (_, cols) = self.model, self.model.grid_shape
        rows = []
        for variant in self.grids:
            shown = self.contents(variant)
            shows_time = variant.time_aware or variant.is_reinforce
            for state in range(model.n_states):
                learned = shown.values is not None and not model.terminal[state]
                rows.append(
                    (
                        variant.label,
                        shown.seeds,
                        tau if shows_time else None,
                        state,
                        *divmod(state, cols),
                        bool(model.terminal[state]),
                        shown.values[state] if learned else None,
                        model.action_names[shown.actions[state]] if learned else None,
                        None if model.terminal[state] else shown.exact_values[state],
                    )
                )
        columns = ("agent", "seeds", "remaining_time", "cell", "row", "column", "goal")
        return Table.of((*columns, "value", "greedy_action", "exact_value"), rows)

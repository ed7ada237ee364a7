"""The Last Moment problem (section 2.1): stay in A, then jump to B at the very last step.

Each agent plays its learned policy on two platforms, A and the trap B, with the time left
written above it and counted down by a row of lamps: Q-learners their greedy policy, REINFORCE
(the "Learner" dropdown) actions drawn from its softmax policy. The plot puts the learned
P(jump in A) against the remaining time beside the exact answers: backward induction for the
time-aware agents (jump only when one step is left), the best stochastic policy for the
time-unaware ones (jump half of the time at T=2, never for T>2, the same at every remaining
time). A time-unaware Q-learner's greedy choice can only be 0 or 1; REINFORCE's probability
can be the 0.5 itself.
"""

from __future__ import annotations

import numpy as np

from app.exports import Table
from app.framing import framed_shot
from app.plot_window import PlotWindow
from app.plots.last_moment_curves import p_jump_figure
from app.scenes.last_moment_episode import drawn_action, episode_text
from app.scenes.last_moment_stage import MAX_LAMPS, Stage
from app.views import view_title
from app.views.base import View
from app.views.learners import LearnerChoice, LearnerVariant, policies
from tl_core.analysis.last_moment import exact_p_jump, learned_p_jump
from tl_core.envs.last_moment import JUMP, STATE_A
from tl_core.time_limits import STANDARD, TIME_AWARE

STEP_SECONDS = 0.6
VIEW_ANGLE = (53.0, 0.0)  # the camera's elevation and azimuth, degrees
FRAME_SECONDS = 0.05
LANE_SPACING = 3.6  # between the variants' scenes, along y
PLOT_ASPECTS = (0.75, 0.6)  # height / width of the plot, compact and large


def policy_p_jump(tables: list[np.ndarray], time_aware: bool, time_limit: int) -> np.ndarray:
    """REINFORCE's P(jump in A) per remaining time 1..T: its softmax policy, averaged over
    seeds (a time-unaware policy has one probability for every remaining time)."""
    p_jump = policies(tables)[..., STATE_A, JUMP].mean(0)
    return p_jump[1:] if time_aware else np.full(time_limit, float(p_jump))


def shown_p_jump(variant: LearnerVariant, tables: list[np.ndarray], time_limit: int):
    """What the plot shows as learned: the greedy choice of Q-learners, the probability of
    REINFORCE's policy."""
    if not tables:
        return None
    measure = policy_p_jump if variant.is_reinforce else learned_p_jump
    return measure(tables, variant.time_aware, time_limit)


class LastMomentView(LearnerChoice, View):
    id = "last-moment"
    title = view_title("last-moment")
    preset = "last-moment"
    reinforce_preset = "last-moment-reinforce"
    time_limit_range = (1, MAX_LAMPS)
    compare_variants = (STANDARD, TIME_AWARE)
    summary = (
        "Two states: stay in A (reward 0) or jump to B (+1); B is a trap (−1 per step). "
        "Best: stay T−1 steps, jump at the last one, which needs the remaining time. "
        "Tabular Q-learning with random actions plays its greedy policy; REINFORCE (a "
        "softmax policy) draws its actions."
    )

    def build(self) -> None:
        self.add_learner_menu()
        self._rng = np.random.default_rng(0)
        self.play_box = self.gui.add_checkbox("Play episodes", True)
        self.plot_window = PlotWindow(self.gui, "P(jump)")
        self.plot_window.on_resize = self._refit
        with self.plot_window.tab:
            plot = self.gui.add_plotly(p_jump_figure([], int(self.config.time_limit)))
        self.plot = self.plot_window.hold(plot, PLOT_ASPECTS)
        self.stages: dict[str, Stage] = {}
        self._figure_key: tuple | None = None
        self.animate_lanes(self.play_box, self.stages, FRAME_SECONDS, STEP_SECONDS, self._step)

    # -- layout -----------------------------------------------------------------------------

    def on_settings(self) -> None:
        with self.lock:
            self.lay_out_lanes(
                self.stages,
                LANE_SPACING,
                lambda label, y: Stage(self.scene, f"{self.root}/{label}", label, y),
            )
            for stage in self.stages.values():
                stage.episode.reset(int(self.config.time_limit), 0)
                stage.place(stage.at(STATE_A))
        if self.visible:
            self._aim()

    # -- what each agent learned -------------------------------------------------------------

    def _agent_of(self, label: str):
        for variant in self.variants():
            if variant.label == label:
                return variant
        return None

    def tables(self, label: str) -> list[tuple[int, np.ndarray]]:
        """(seed, table) of each run of one variant trained with the current time limit."""
        limit = int(self.config.time_limit)
        return [
            (run.spec.seed, np.asarray(run.arrays["q"]))
            for run in self.snapshots(label)
            if int(run.spec.config["time_limit"]) == limit
        ]

    def redraw(self) -> None:
        limit, gamma = int(self.config.time_limit), float(self.config.gamma)
        curves, key = [], [limit, gamma]
        for variant in self.variants():
            label = variant.label
            tables = [table for _, table in self.tables(label)]
            learned = shown_p_jump(variant, tables, limit)
            correct = exact_p_jump(variant.switches, limit, gamma)
            curves.append((label, learned, correct))
            key.append((label, None if learned is None else tuple(learned.round(4))))
            stage = self.stages.get(label)
            if stage is not None and not tables:
                stage.title.text = label
                stage.info.text = self.waiting_text(label)
        if tuple(key) != self._figure_key:
            self._figure_key = tuple(key)
            colors = {variant.label: variant.color for variant in self.variants()}
            self.plot.figure = p_jump_figure(curves, limit, colors)

    # -- the episodes, one step every STEP_SECONDS -------------------------------------------

    def _step(self, label: str, stage: Stage, now: float) -> None:
        limit = int(self.config.time_limit)
        agent = self._agent_of(label)
        tables = self.tables(label)
        episode = stage.episode
        if agent is None or not tables:
            stage.info.text = self.waiting_text(label)
            stage.show_lamps(limit, limit)
            return
        if episode.time_limit != limit or episode.finished_for >= 1:
            episode.reset(limit, (episode.seed_index + 1) % len(tables))
            stage.place(stage.at(STATE_A))
        elif episode.remaining == 0:
            episode.finished_for += 1
        else:
            _, table = tables[episode.seed_index % len(tables)]
            if agent.is_reinforce:
                policy = policies([table])[0]
                action = drawn_action(
                    policy, agent.time_aware, episode.state, episode.remaining, self._rng.random()
                )
                episode.take(action, now)
            else:
                episode.step(table, agent.time_aware, now)
        seed, _ = tables[episode.seed_index % len(tables)]
        stage.title.text = f"{label}\nseed {seed}"
        stage.info.text = episode_text(episode)
        stage.show_lamps(limit, episode.remaining)

    def export_table(self) -> Table:
        """The plot's curves: each agent's learned P(jump in A) per remaining time (its
        seeds' greedy choices, or REINFORCE's probabilities, averaged) beside the exact
        answer."""
        limit, gamma = int(self.config.time_limit), float(self.config.gamma)
        rows = []
        for variant in self.variants():
            tables = [table for _, table in self.tables(variant.label)]
            learned = shown_p_jump(variant, tables, limit)
            exact = exact_p_jump(variant.switches, limit, gamma)
            learned_at = [None] * limit if learned is None else list(learned)
            rows += [
                (variant.label, len(tables), tau, learned_at[tau - 1], exact[tau - 1])
                for tau in range(1, limit + 1)
            ]
        columns = ("agent", "seeds", "remaining_time", "learned_p_jump", "exact_p_jump")
        return Table.of(columns, rows)

    # -- visibility and camera ---------------------------------------------------------------

    def on_visibility(self, visible: bool) -> None:
        with self.lock:
            for stage in self.stages.values():
                stage.set_visible(visible)
        if visible:
            self._aim()

    def _aim(self) -> None:
        self.session.frame(framed_shot(self.stages.values(), VIEW_ANGLE, self.covers()))

    def _refit(self) -> None:
        if self.visible:
            self.session.reframe(framed_shot(self.stages.values(), VIEW_ANGLE, self.covers()))

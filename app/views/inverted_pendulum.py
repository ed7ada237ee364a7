"""InvertedPendulum's values (the paper's Fig. 4): what each agent expects to earn, live.

The pendulum earns 1 per step it stays up, for at most T=1000 steps, so from step t a
perfect balancer earns sum_{k < T-t} gamma^k = (1 - gamma^(T-t)) / (1 - gamma). The time-aware
agent sees the remaining time and learns that decay; the standard agent cannot tell step 10
from step 990 and learns one flat estimate. The plot shows each agent's V(s_t) (its critic,
`policy.value_of`) during the current episode, with the perfect balancer's return.
"""

from __future__ import annotations

import numpy as np

from app.exports import Table
from app.playback.playing_copy import PlayingCopy
from app.plot_window import PlotWindow
from app.plots.pendulum_values import values_figure
from app.views import view_title
from app.views.mujoco_view import Lane, MujocoView, mix, variant_color
from tl_core.time_limits import STANDARD, TIME_AWARE

PLOT_HZ = 2.0
RAIL_GAP = 2.8  # metres between the copies (the rail is 2 m long)
PLOT_ASPECTS = (0.7, 0.62)  # height / width of the plot, compact and large


def perfect_return(time_limit: int, gamma: float) -> np.ndarray:
    """sum_{k < T-t} gamma^k for t = 0..T: the return from step t of a pendulum kept up."""
    remaining = time_limit - np.arange(time_limit + 1, dtype=float)
    if gamma >= 1.0:
        return remaining
    return (1.0 - gamma**remaining) / (1.0 - gamma)


def padded(values: list[float], length: int) -> np.ndarray:
    """`values` followed by NaN (no point drawn) up to `length`."""
    out = np.full(length, np.nan)
    count = min(len(values), length)
    out[:count] = values[:count]
    return out


class InvertedPendulumView(MujocoView):
    id = "inverted-pendulum"
    title = view_title("inverted-pendulum")
    preset = "inverted-pendulum-values"
    campaign = ("fig4-inverted-pendulum", ("preset",))
    compare_variants = (TIME_AWARE, STANDARD)
    default_compare = True
    lane_step = (RAIL_GAP, 0.0, 0.0)
    tint = 0.75
    label_position = (0.0, 0.0, 0.95)
    view_angle = (15.0, 0.0)
    lane_box = ((-1.25, -0.4, -0.12), (1.25, 0.4, 0.9))  # the plate, the rail, the pole
    restart_delay = 0.5
    summary = (
        "InvertedPendulum-v5, T=1000: +1 per step kept up. The plot: each agent's value "
        "estimate V(s_t) during the current episode. TA's decays with the time left, as the "
        "return it can still earn does; the standard agent's is flat."
    )

    def build_controls(self) -> None:
        self.values: dict[int, list[float]] = {}  # copy index -> V(s_t), t = 0, 1, ...
        self._since_plot = 0.0
        self.plot = None

    def decorate(self, lane: Lane) -> None:
        lane.add(
            self.scene.add_box(
                f"{lane.world_name}/plate",
                color=mix(lane.color, (255, 255, 255), 0.7),
                dimensions=(2.5, 0.8, 0.01),
                position=(0.0, 0.0, -0.12),
            )
        )
        copy = lane.copy
        self.values[copy.index] = [float(copy.policy.value_of(copy.obs))]

    def on_layout(self) -> None:
        if self.plot_window is None:
            with self.folder:
                self.plot_window = PlotWindow(self.gui, "V(s_t)")
                self.plot_window.on_resize = lambda: self.session.reframe(self.shot())
                self.plot_window.set_visible(self.visible)
            with self.plot_window.tab:
                plot = self.gui.add_plotly(self._figure())
            self.plot = self.plot_window.hold(plot, PLOT_ASPECTS)
        else:
            self.plot.figure = self._figure()

    def _figure(self):
        limit = self.play_time_limit()
        lines = [
            (
                copy.label,
                variant_color(copy.label),
                padded(self.values.get(copy.index, []), limit + 1),
            )
            for copy in self.player_copies()
        ]
        return values_figure(lines, perfect_return(limit, float(self.config.gamma)), limit)

    def player_copies(self) -> list[PlayingCopy]:
        return [lane.copy for lane in self.lanes]

    def on_episode_start(self, lane: Lane) -> None:
        copy = lane.copy
        self.values[copy.index] = [float(copy.policy.value_of(copy.obs))]

    def on_step(self, lane: Lane, reward: float, terminated: bool, truncated: bool, info) -> None:
        if not terminated:  # a fallen pendulum's state has no value to estimate
            copy = lane.copy
            self.values[copy.index].append(float(copy.policy.value_of(copy.obs)))

    def on_frame(self, elapsed: float) -> None:
        self._since_plot += elapsed
        if self.plot is not None and self._since_plot >= 1.0 / PLOT_HZ:
            self._since_plot = 0.0
            self.plot.figure = self._figure()

    def export_table(self) -> Table:
        """The plot's series: each agent's V(s_t) at every step t of its current episode, and
        the return a pendulum kept up earns from step t."""
        limit = self.play_time_limit()
        perfect = perfect_return(limit, float(self.config.gamma))
        rows = [
            (copy.label, seed, copy.policy_step, copy.episodes, t, value, perfect[t])
            for copy in self.player_copies()
            for seed in [self.playing_seeds.get(copy.label)]
            for t, value in enumerate(list(self.values.get(copy.index, []))[: limit + 1])
        ]
        columns = ("agent", "seed", "policy_step", "episode", "t", "value", "perfect_return")
        return Table.of(columns, rows)

    def status_lines(self, copy: PlayingCopy) -> list[str]:
        values = self.values.get(copy.index) or [float("nan")]
        return [f"step {copy.step} / {copy.time_limit}, V(s_t) = {values[-1]:.1f}"]

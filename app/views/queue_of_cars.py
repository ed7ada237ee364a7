"""The Queue of Cars (section 2.3, Fig. 2): when to overtake, given the time left.

Each agent drives its car (red) behind a queue, 9 slots from the exit, with T=15 steps. "Safe"
waits in the queue (the queue creeps forward one slot half of the time); "dangerous" pulls into
the oncoming lane (one slot ahead 80% of the time, a crash 10%). The strip beside each road is
the agent's P(dangerous) per slot at the current remaining time, on cividis (0 dark blue, 1
yellow) as in the heat maps. The heat maps put the learned P(dangerous) over (slot,
remaining time) beside the time-limited optimum (backward induction): safe with time to
spare, dangerous near the limit, and a × where both actions are worth the same because the
exit is out of reach.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.exports import Table
from app.framing import framed_shot
from app.plot_window import PlotWindow
from app.plots.queue_heatmaps import heatmap_figure
from app.scenes.queue_road import Road
from app.throttle import Throttle
from app.views import view_title
from app.views.base import View
from tl_core.analysis.queue_of_cars import optimum_p_dangerous, snapshot_p_dangerous
from tl_core.time_limits import STANDARD, TIME_AWARE

LEARNERS = {"Tabular Q-learning": "queue-of-cars-tabular", "PPO (Fig. 2)": "queue-of-cars-ppo"}
DEFAULT_LEARNER = "Tabular Q-learning"

STEP_SECONDS = 0.6
VIEW_ANGLE = (60.0, 0.0)  # the camera's elevation and azimuth, degrees
FRAME_SECONDS = 0.05
FIGURE_SECONDS = 0.5  # plots are resent at most twice a second
ROAD_SPACING = 3.4  # between the variants' roads, along y
PLOT_ASPECTS = (0.8, 0.62)  # height / width of the heat maps, compact and large


class QueueOfCarsView(View):
    id = "queue-of-cars"
    title = view_title("queue-of-cars")
    preset = LEARNERS[DEFAULT_LEARNER]
    compare_variants = (STANDARD, TIME_AWARE)
    summary = (
        "The exit is 9 slots away and T=15. Safe: advance with probability 0.5. Dangerous "
        "(overtake): advance 0.8, crash 0.1. Heat maps: P(dangerous) per slot and remaining "
        "time, learned against the time-limited optimum (0 dark blue, 1 yellow; × where both "
        "actions are worth the same)."
    )

    def build(self) -> None:
        gui = self.gui
        self.learner = gui.add_dropdown(
            "Learner",
            tuple(LEARNERS),
            initial_value=DEFAULT_LEARNER,
            hint="PPO is the paper's Fig. 2 (400k steps, 1-2 minutes a run); tabular is instant",
        )
        self.learner.on_update(lambda _event: self._choose_learner())
        self.play_box = gui.add_checkbox("Play episodes", True)
        limit = int(self.config.time_limit)
        p, hopeless = optimum_p_dangerous(limit, float(self.config.gamma))
        self.plot_window = PlotWindow(gui, "P(dangerous)")
        self.plot_window.on_resize = self._refit
        with self.plot_window.tab:
            plot = gui.add_plotly(heatmap_figure([("Optimum", p)], hopeless, limit))
        self.plot = self.plot_window.hold(plot, PLOT_ASPECTS)
        self.roads: dict[str, Road] = {}
        self.per_seed: dict[str, list[tuple[int, np.ndarray]]] = {}
        self._cache: dict[tuple[str, int], np.ndarray] = {}
        self._figure_key: tuple | None = None
        self._figure: tuple | None = None  # the newest (panels, hopeless, limit, title)
        self._send_figure = Throttle(self._publish_figure, 1.0 / FIGURE_SECONDS)
        self._rng = np.random.default_rng(0)
        self.animate_lanes(self.play_box, self.roads, FRAME_SECONDS, STEP_SECONDS, self._step)

    def _choose_learner(self) -> None:
        preset = LEARNERS.get(str(self.learner.value))
        if preset is None or preset == self.preset:
            return
        if preset.endswith("ppo"):
            import tl_core.agents.policy  # noqa: F401  (torch loads here, not in a redraw)
        self.preset = preset  # an instance attribute: View reads self.preset everywhere
        self.request_runs()

    # -- layout -----------------------------------------------------------------------------

    def on_settings(self) -> None:
        with self.lock:
            self.lay_out_lanes(
                self.roads,
                ROAD_SPACING,
                lambda label, y: Road(self.scene, f"{self.root}/{label}", label, y),
            )
            for label, road in self.roads.items():
                road.drive.reset(int(self.config.time_limit), 0)
                road.reset_pose()
                road.info.text = self.waiting_text(label)
        if self.visible:
            self._aim()

    # -- what each agent learned -------------------------------------------------------------

    def learned(self, label: str) -> list[tuple[int, np.ndarray]]:
        """(seed, P(dangerous) over (remaining time, slot)) of each run of one variant."""
        limit = int(self.config.time_limit)
        out = []
        for run in self.snapshots(label):
            config = run.spec.config
            if run.spec.preset != self.preset or int(config["time_limit"]) != limit:
                continue  # a run of the learner or limit shown a moment ago
            key = (run.run_id, run.snapshot_step)
            if key not in self._cache:
                self._cache[key] = snapshot_p_dangerous(
                    run.arrays, bool(config["time_aware"]), limit
                )
            out.append((run.spec.seed, self._cache[key]))
        return out

    def redraw(self) -> None:
        limit, gamma = int(self.config.time_limit), float(self.config.gamma)
        optimum, hopeless = optimum_p_dangerous(limit, gamma)
        learner = "PPO" if self.preset.endswith("ppo") else "Q-learning"
        panels: list[tuple[str, np.ndarray | None]] = []
        key: list[Any] = [self.preset, limit, gamma]
        self.per_seed = {}
        for variant in self.variants():
            label = variant.label
            runs = self.learned(label)
            self.per_seed[label] = runs
            mean = np.mean([p for _, p in runs], axis=0) if runs else None
            title = label + ("" if runs else ": training…")
            panels.append((title, mean))
            key.append((title, None if mean is None else mean.round(3).tobytes()))
            road = self.roads.get(label)
            if road is not None and not runs:
                road.title.text = f"{label} ({learner})"
                road.info.text = self.waiting_text(label)
                road.show_strip(None)
        panels.append(("Optimum", optimum))
        live = {k for k in self._cache if any(k[0] == r.run_id for r in self.binding.runs())}
        self._cache = {k: v for k, v in self._cache.items() if k in live}
        title = f"P(dangerous): learned by {learner}, and the optimum"
        if tuple(key) != self._figure_key:
            self._figure_key = tuple(key)
            self._figure = (panels, hopeless, limit, title)
            self._send_figure()

    def _publish_figure(self) -> None:
        figure = self._figure
        if figure is not None and not self.closed:
            self.plot.figure = heatmap_figure(*figure)

    # -- the episodes, one step every STEP_SECONDS -------------------------------------------

    def _step(self, label: str, road: Road, now: float) -> None:
        runs = self.per_seed.get(label) or []
        drive = road.drive
        if not runs:
            return
        limit = int(self.config.time_limit)
        if drive.time_limit != limit or drive.ended_for >= 2:
            drive.reset(limit, (drive.seed_index + 1) % len(runs))
            road.reset_pose()
        elif drive.ended:
            drive.ended_for += 1
        elif drive.move is None:
            _, p = runs[drive.seed_index % len(runs)]
            drive.step(float(p[drive.remaining - 1, drive.slot]), self._rng, now)
        seed, p = runs[drive.seed_index % len(runs)]
        learner = "PPO" if self.preset.endswith("ppo") else "Q-learning"
        road.title.text = f"{label} ({learner})\nseed {seed}"
        road.info.text = drive.text()
        road.show_strip(p[drive.remaining - 1] if drive.remaining > 0 else None)

    # -- visibility and camera ---------------------------------------------------------------

    def on_visibility(self, visible: bool) -> None:
        with self.lock:
            for road in self.roads.values():
                road.set_visible(visible)
        if visible:
            self._aim()

    def _aim(self) -> None:
        self.session.frame(framed_shot(self.roads.values(), VIEW_ANGLE, self.covers()))

    def _refit(self) -> None:
        if self.visible:
            self.session.reframe(framed_shot(self.roads.values(), VIEW_ANGLE, self.covers()))

    def export_table(self) -> Table:
        """The heat maps' cells: P(dangerous) per slot and remaining time of each agent
        (averaged over its seeds) and of the optimum, and whether both actions are worth the
        same there (the × cells: the exit is out of reach)."""
        limit, gamma = int(self.config.time_limit), float(self.config.gamma)
        optimum, hopeless = optimum_p_dangerous(limit, gamma)
        learner = "PPO" if self.preset.endswith("ppo") else "Q-learning"
        panels = [
            (label, learner, len(runs), np.mean([p for _, p in runs], axis=0) if runs else None)
            for label, runs in self.per_seed.items()
        ]
        panels.append(("Optimum", "backward induction", None, optimum))
        cells = [(tau, slot) for tau in range(1, limit + 1) for slot in range(optimum.shape[1])]
        rows = [
            (panel, how, seeds, tau, slot, None if p is None else p[tau - 1, slot], equal)
            for panel, how, seeds, p in panels
            for tau, slot in cells
            for equal in [bool(hopeless[tau - 1, slot])]
        ]
        columns = ("panel", "learner", "seeds", "remaining_time", "slot", "p_dangerous")
        return Table.of((*columns, "both_equal"), rows)

    def close(self) -> None:
        self._send_figure.cancel()
        super().close()

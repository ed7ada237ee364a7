"""The Queue of Cars (section 2.3, Fig. 3): when to overtake, given the time left.

Each agent drives its car (red) behind a queue, 9 slots from the exit, with T=15 steps. "Safe"
waits in the queue (the queue creeps forward one slot half of the time); "dangerous" pulls into
the oncoming lane (one slot ahead 80% of the time, a crash 10%). The strip beside each road is
the agent's P(dangerous) per slot at the current remaining time, black 0 to white 1 as in the
paper. The heat maps put the learned P(dangerous) over (slot, remaining time) beside the
time-limited optimum (backward induction): safe with time to spare, dangerous near the limit,
and marked cells where both actions are worth the same because the exit is out of reach.
"""

from __future__ import annotations

import functools
import threading
import time
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from app.views import view_title
from app.views.base import View
from tl_core import exact
from tl_core.describe import queue_of_cars_p_dangerous
from tl_core.envs.queue_of_cars import CRASHED, DANGEROUS, N_SLOTS, SAFE, queue_of_cars_model
from tl_core.time_limits import STANDARD, TIME_AWARE

LEARNERS = {"Tabular Q-learning": "queue-of-cars-tabular", "PPO (Fig. 3)": "queue-of-cars-ppo"}
DEFAULT_LEARNER = "Tabular Q-learning"
TIE = 1e-9  # Q values closer than this are equal: the optimum has no preference

STEP_SECONDS = 0.6
FRAME_SECONDS = 0.05
MOVE_SECONDS = 0.4
FIGURE_SECONDS = 0.5  # plots are resent at most twice a second
SLOT = 1.2  # road length per slot
LANE = 0.8  # from the queue's lane to the oncoming one (+y)
ROAD_SPACING = 3.4  # between the variants' roads, along y
EXIT_X = N_SLOTS * SLOT
CAR_COLOURS = [(90, 125, 185), (195, 160, 80), (95, 150, 110), (150, 105, 160)]
AGENT_COLOUR = (215, 35, 35)
ONCOMING_COLOUR = (240, 190, 30)


# -- what is drawn, as plain functions (tested without a browser) ------------------------------


@functools.lru_cache(maxsize=64)
def optimum_p_dangerous(time_limit: int, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """(P(dangerous), hopeless) over (remaining time 1..T, slot) from backward induction.

    The optimum overtakes where the dangerous action is worth strictly more; where both are
    worth the same (the exit cannot be reached in the time left) it has no preference.
    """
    q = exact.backward_induction(queue_of_cars_model(), time_limit, gamma)[1:, :N_SLOTS]
    dangerous, safe = q[..., DANGEROUS], q[..., SAFE]
    p = (dangerous > safe + TIE).astype(float)
    hopeless = np.abs(dangerous - safe) <= TIE
    p.setflags(write=False)
    hopeless.setflags(write=False)
    return p, hopeless


def tabular_p_dangerous(table: np.ndarray, time_aware: bool, time_limit: int) -> np.ndarray:
    """The greedy P(dangerous) of a Q table over (remaining time 1..T, slot): 0 or 1."""
    q = np.asarray(table)
    if time_aware:
        q = q[1 : time_limit + 1, :N_SLOTS]
    else:
        q = np.broadcast_to(q[None, :N_SLOTS], (time_limit, N_SLOTS, q.shape[-1]))
    return (q[..., DANGEROUS] > q[..., SAFE]).astype(float)


def ppo_p_dangerous(arrays: dict[str, Any], time_aware: bool, time_limit: int) -> np.ndarray:
    """P(dangerous) of a PPO policy snapshot over (remaining time 1..T, slot)."""
    from tl_core.agents.policy import NumpyActorCritic

    policy = NumpyActorCritic.from_arrays(arrays)
    return queue_of_cars_p_dangerous(policy, time_limit, time_aware)


def snapshot_p_dangerous(arrays: dict[str, Any], time_aware: bool, time_limit: int) -> np.ndarray:
    """P(dangerous) of any snapshot: a Q table ("q") or a PPO policy."""
    if "q" in arrays:
        return tabular_p_dangerous(arrays["q"], time_aware, time_limit)
    return ppo_p_dangerous(arrays, time_aware, time_limit)


def heatmap_figure(
    panels: list[tuple[str, np.ndarray | None]],
    hopeless: np.ndarray,
    time_limit: int,
    title: str = "P(dangerous)",
) -> go.Figure:
    """One heat map per panel over (slot, remaining time), black 0 to white 1, with the cells
    where the optimum is indifferent (the exit is out of reach) marked."""
    figure = make_subplots(
        rows=1,
        cols=len(panels),
        shared_yaxes=True,
        horizontal_spacing=0.04,
        subplot_titles=[title for title, _ in panels],
    )
    slots, taus = np.arange(N_SLOTS), np.arange(1, time_limit + 1)
    marked_t, marked_s = np.nonzero(hopeless)
    for column, (_, p) in enumerate(panels, start=1):
        z = np.full((time_limit, N_SLOTS), np.nan) if p is None else p
        figure.add_trace(
            go.Heatmap(
                z=z,
                x=slots,
                y=taus,
                zmin=0.0,
                zmax=1.0,
                colorscale=[[0.0, "rgb(0,0,0)"], [1.0, "rgb(255,255,255)"]],
                xgap=1,
                ygap=1,
                showscale=column == len(panels),
                colorbar={"title": {"text": "P(dang.)"}, "thickness": 10, "len": 0.8},
                hovertemplate="slot %{x}, remaining time %{y}: P(dangerous) %{z:.2f}"
                "<extra></extra>",
            ),
            row=1,
            col=column,
        )
        figure.add_trace(
            go.Scatter(
                x=slots[marked_s],
                y=taus[marked_t],
                mode="markers",
                marker={"symbol": "x-thin", "size": 7, "line": {"width": 1.5, "color": "orange"}},
                name="exit out of reach: both actions equal",
                showlegend=column == 1,
                hoverinfo="skip",
            ),
            row=1,
            col=column,
        )
        figure.update_xaxes(
            title_text="slot", dtick=2, range=[-0.5, N_SLOTS - 0.5], row=1, col=column
        )
    figure.update_yaxes(dtick=2, range=[0.5, time_limit + 0.5])
    figure.update_yaxes(title_text="remaining time", row=1, col=1)
    figure.update_layout(
        title={"text": title, "x": 0.5, "font": {"size": 13}},
        height=420,
        margin={"l": 45, "r": 5, "t": 60, "b": 10},
        legend={"orientation": "h", "y": -0.22, "font": {"size": 10}},
        plot_bgcolor="rgb(200,200,210)",
        template="plotly_white",
    )
    figure.update_annotations(font_size=11)
    return figure


# -- the scene ---------------------------------------------------------------------------------


def _box_mesh(extents: tuple[float, float, float], centre: tuple[float, float, float]):
    import trimesh

    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(centre)
    return mesh


def _car_mesh() -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    body = _box_mesh((0.9, 0.46, 0.2), (0.0, 0.0, 0.14))
    cabin = _box_mesh((0.48, 0.4, 0.16), (-0.06, 0.0, 0.32))
    mesh = trimesh.util.concatenate([body, cabin])
    return mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32)


def _yaw(angle: float) -> tuple[float, float, float, float]:
    return (float(np.cos(angle / 2)), 0.0, 0.0, float(np.sin(angle / 2)))


def _smooth(f: float) -> float:
    return f * f * (3.0 - 2.0 * f)


class Drive:
    """One episode as it is played: the agent's slot, the queue, the time left, and the move
    under way (interpolated between steps)."""

    def __init__(self, time_limit: int) -> None:
        self.reset(time_limit, 0)

    def reset(self, time_limit: int, seed_index: int) -> None:
        self.time_limit, self.seed_index = time_limit, seed_index
        self.slot, self.remaining = 0, time_limit
        self.cars = np.arange(1.0, N_SLOTS, dtype=float)  # the queue ahead: slots 1..8
        self.outcome = "start"
        self.action: int | None = None
        self.ended_for = 0
        self.move: dict[str, Any] | None = None

    @property
    def ended(self) -> bool:
        return self.outcome in ("exit", "crash") or self.remaining == 0

    def step(self, p_dangerous: float, rng: np.random.Generator, now: float) -> None:
        """Choose an action with probability `p_dangerous` of overtaking, sample the model."""
        model = queue_of_cars_model()
        action = DANGEROUS if rng.random() < p_dangerous else SAFE
        after = int(rng.choice(model.n_states, p=model.transitions[self.slot, action]))
        cars_before, slot_before = self.cars.copy(), self.slot
        swerve = "none"
        if after == CRASHED:
            self.outcome, swerve = "crash", "crash"
        elif after == self.slot + 1 and action == SAFE:
            self.cars = self.cars + 1.0  # the whole queue creeps forward
            self.outcome = "advanced"
        elif after == self.slot + 1:
            passed = np.isclose(self.cars, self.slot + 1)
            self.cars = np.where(passed, float(self.slot), self.cars)
            self.outcome, swerve = "overtook", "out-in"
        else:
            self.outcome = "waited" if action == SAFE else "blocked"
            swerve = "out-in" if action == DANGEROUS else "none"
        if after != CRASHED:
            self.slot = after
        if self.slot == N_SLOTS:
            self.outcome = "exit"
        self.action = action
        self.remaining -= 1
        self.move = {
            "start": now,
            "from": float(slot_before),
            "to": float(self.slot),
            "swerve": swerve,
            "cars_from": cars_before,
            "cars_to": self.cars.copy(),
        }

    def text(self) -> str:
        head = "time is up" if self.remaining == 0 and self.outcome != "exit" else None
        head = head or f"remaining time {self.remaining}"
        what = {
            "start": "slot 0, 9 slots to the exit",
            "advanced": "safe: the queue moved",
            "waited": "safe: waiting",
            "overtook": "dangerous: overtook",
            "blocked": "dangerous: no gap, back in line",
            "crash": "dangerous: CRASH!",
            "exit": "reached the exit: +1",
        }[self.outcome]
        return f"{head}\n{what}"


class Road:
    """One agent's road: two lanes, the exit, the queue, the agent's car, an oncoming car that
    only comes for a crash, and a strip with P(dangerous) per slot at the current time."""

    def __init__(self, scene, name: str, label: str, y: float) -> None:
        self.scene, self.label, self.y = scene, label, y
        vertices, faces = _car_mesh()
        length = EXIT_X + 2.0
        lane_marks = np.array(
            [
                [[x, y + LANE / 2, 0.005], [x + 0.4, y + LANE / 2, 0.005]]
                for x in np.arange(-0.7, EXIT_X, 0.8)
            ],
            dtype=np.float32,
        )
        strip = _box_mesh((SLOT * 0.92, 0.38, 0.04), (0.0, 0.0, 0.0))
        self.strip_y = y - 0.75
        self.handles: list[Any] = [
            scene.add_box(
                f"{name}/road",
                color=(75, 75, 82),
                dimensions=(length, 1.7, 0.06),
                position=(EXIT_X / 2 - 0.2, y + LANE / 2, -0.03),
            ),
            scene.add_line_segments(
                f"{name}/lane_marks", lane_marks, (235, 235, 235), thickness=0.05
            ),
            scene.add_box(
                f"{name}/exit",
                color=(60, 180, 80),
                dimensions=(SLOT * 0.95, 0.8, 0.03),
                position=(EXIT_X, y, 0.01),
            ),
            scene.add_label(
                f"{name}/exit_label",
                "EXIT +1",
                position=(EXIT_X, y - 0.3, 0.05),
                anchor="top-center",
                font_screen_scale=0.9,
            ),
            scene.add_label(
                f"{name}/strip_label",
                "P(dangerous) now",
                position=(-0.75, self.strip_y, 0.0),
                anchor="center-right",
                font_screen_scale=0.75,
            ),
            scene.add_label(
                f"{name}/oncoming_label",
                "oncoming lane",
                position=(EXIT_X + 0.7, y + LANE, 0.05),
                anchor="center-left",
                font_screen_scale=0.7,
            ),
        ]
        for slot in range(N_SLOTS):
            self.handles.append(
                scene.add_label(
                    f"{name}/slot{slot}",
                    str(slot),
                    position=(slot * SLOT, self.strip_y - 0.3, 0.0),
                    anchor="top-center",
                    font_screen_scale=0.65,
                )
            )
        self.strip = scene.add_batched_meshes_simple(
            f"{name}/strip",
            vertices=strip.vertices.astype(np.float32),
            faces=strip.faces.astype(np.int32),
            batched_wxyzs=np.tile([1.0, 0, 0, 0], (N_SLOTS, 1)),
            batched_positions=np.array([[s * SLOT, self.strip_y, 0.0] for s in range(N_SLOTS)]),
            batched_colors=np.full((N_SLOTS, 3), 128, dtype=np.uint8),
            lod="off",
        )
        n_cars = N_SLOTS - 1
        self.queue = scene.add_batched_meshes_simple(
            f"{name}/queue",
            vertices=vertices,
            faces=faces,
            batched_wxyzs=np.tile([1.0, 0, 0, 0], (n_cars, 1)),
            batched_positions=np.zeros((n_cars, 3)),
            batched_scales=np.zeros(n_cars, dtype=np.float32),
            batched_colors=np.array(
                [CAR_COLOURS[i % len(CAR_COLOURS)] for i in range(n_cars)], dtype=np.uint8
            ),
            lod="off",
        )
        self.agent = scene.add_mesh_simple(
            f"{name}/agent", vertices, faces, color=AGENT_COLOUR, flat_shading=True
        )
        self.oncoming = scene.add_mesh_simple(
            f"{name}/oncoming",
            vertices,
            faces,
            color=ONCOMING_COLOUR,
            wxyz=_yaw(np.pi),
            flat_shading=True,
            visible=False,
        )
        self.burst = scene.add_icosphere(
            f"{name}/burst",
            radius=0.45,
            color=(255, 120, 20),
            opacity=0.75,
            visible=False,
        )
        self.title = scene.add_label(
            f"{name}/title", label, position=(-1.4, y + LANE / 2, 0.1), anchor="center-right"
        )
        self.info = scene.add_label(
            f"{name}/info", "training…", anchor="bottom-center", font_screen_scale=0.95
        )
        self.handles += [self.strip, self.queue, self.agent, self.title, self.info]
        self.visible, self.crash_shown = True, (False, False)
        self._scales: np.ndarray | None = None
        self.drive = Drive(1)
        self.pose(0.0, 0.0, 0.0)
        self.show_cars(self.drive.cars)

    # -- posing ---------------------------------------------------------------------------

    def pose(self, slot: float, lateral: float, yaw: float) -> None:
        position = np.array([slot * SLOT, self.y + lateral, 0.0])
        self.agent.position = tuple(position)
        self.agent.wxyz = _yaw(yaw)
        self.info.position = (float(position[0]), float(position[1]), 0.55)

    def show_cars(self, cars: np.ndarray) -> None:
        present = ~np.isnan(cars)
        positions = np.zeros((len(cars), 3))
        positions[present, 0] = cars[present] * SLOT
        positions[:, 1] = self.y
        self.queue.batched_positions = positions
        scales = present.astype(np.float32)  # cars gone through the exit: scale 0
        if self._scales is None or not np.array_equal(scales, self._scales):
            self._scales = scales
            self.queue.batched_scales = scales

    def show_crash(self, oncoming: tuple[float, float, float] | None, burst) -> None:
        """The oncoming car (None: none coming) and the burst of a collision (None: none)."""
        self.crash_shown = (oncoming is not None, burst is not None)
        if oncoming is not None:
            self.oncoming.position = oncoming
        if burst is not None:
            self.burst.position = burst
        self.oncoming.visible = self.visible and self.crash_shown[0]
        self.burst.visible = self.visible and self.crash_shown[1]

    def show_strip(self, p_now: np.ndarray | None) -> None:
        if p_now is None:
            colours = np.full((N_SLOTS, 3), 128, dtype=np.uint8)
        else:
            grey = np.clip(20 + 235 * np.asarray(p_now), 0, 255).astype(np.uint8)
            colours = np.repeat(grey[:, None], 3, axis=1)
        self.strip.batched_colors = colours

    def reset_pose(self) -> None:
        self.show_crash(None, None)
        self.pose(self.drive.slot, 0.0, 0.0)
        self.show_cars(self.drive.cars)

    def frame(self, now: float) -> None:
        """Advance the move under way by one animation frame."""
        move = self.drive.move
        if move is None:
            return
        f = min(1.0, (now - move["start"]) / MOVE_SECONDS)
        e = _smooth(f)
        cars = move["cars_from"] + (move["cars_to"] - move["cars_from"]) * e
        if move["swerve"] == "crash":
            out = _smooth(min(1.0, 2.0 * f))
            slot = move["from"] + 0.35 * out
            self.pose(slot, LANE * out, 0.5 * out if f < 1.0 else 0.6)
            contact = slot * SLOT + 0.95
            start = contact + 4.0 * SLOT
            x = start + (contact - start) * _smooth(f)
            burst = (contact - 0.45, self.y + LANE, 0.3) if f >= 1.0 else None
            self.show_crash((x, self.y + LANE, 0.0), burst)
        elif move["swerve"] == "out-in":
            slot = move["from"] + (move["to"] - move["from"]) * e
            turn = 0.35 if move["to"] > move["from"] else 0.2  # out to the left, then back
            self.pose(slot, LANE * np.sin(np.pi * f), turn * np.sin(2.0 * np.pi * f))
        else:
            self.pose(move["from"] + (move["to"] - move["from"]) * e, 0.0, 0.0)
        if f >= 1.0:
            cars = np.where(move["cars_to"] >= N_SLOTS, np.nan, move["cars_to"])  # gone out
            self.drive.cars = cars
            self.drive.move = None
        self.show_cars(cars)

    def set_visible(self, visible: bool) -> None:
        self.visible = visible
        for handle in self.handles:
            handle.visible = visible
        self.oncoming.visible = visible and self.crash_shown[0]
        self.burst.visible = visible and self.crash_shown[1]

    def remove(self) -> None:
        for handle in (*self.handles, self.oncoming, self.burst):
            handle.remove()


class QueueOfCarsView(View):
    id = "queue-of-cars"
    title = view_title("queue-of-cars")
    preset = LEARNERS[DEFAULT_LEARNER]
    compare_variants = (STANDARD, TIME_AWARE)
    summary = (
        "The exit is 9 slots away and T=15. Safe: advance with probability 0.5. Dangerous "
        "(overtake): advance 0.8, crash 0.1. Heat maps: P(dangerous) per slot and remaining "
        "time, learned against the time-limited optimum (0 black, 1 white)."
    )

    def build(self) -> None:
        gui = self.gui
        self.learner = gui.add_dropdown(
            "Learner",
            tuple(LEARNERS),
            initial_value=DEFAULT_LEARNER,
            hint="PPO is the paper's Fig. 3 (400k steps, 1-2 minutes a run); tabular is instant",
        )
        self.learner.on_update(lambda _event: self._choose_learner())
        self.play_box = gui.add_checkbox("Play episodes", True)
        limit = int(self.config.time_limit)
        p, hopeless = optimum_p_dangerous(limit, float(self.config.gamma))
        self.plot = gui.add_plotly(heatmap_figure([("Optimum", p)], hopeless, limit), aspect=0.9)
        self.roads: dict[str, Road] = {}
        self.per_seed: dict[str, list[tuple[int, np.ndarray]]] = {}
        self._cache: dict[tuple[str, int], np.ndarray] = {}
        self._figure_key: tuple | None = None
        self._figure_sent = 0.0
        self._rng = np.random.default_rng(0)
        self._stop = threading.Event()
        self._next_step = 0.0
        self._player = threading.Thread(target=self._play, daemon=True)
        self._player.start()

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
            labels = [variant.label for variant in self.variants()]
            for label in list(self.roads):
                if label not in labels:
                    self.roads.pop(label).remove()
            for index, label in enumerate(labels):
                road = self.roads.get(label)
                if road is None or road.y != -index * ROAD_SPACING:
                    if road is not None:
                        road.remove()
                    road = Road(self.scene, f"{self.root}/{label}", label, -index * ROAD_SPACING)
                    road.set_visible(self.visible)
                    self.roads[label] = road
                road.drive.reset(int(self.config.time_limit), 0)
                road.reset_pose()
                road.info.text = self._waiting_text(label)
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
                road.info.text = self._waiting_text(label)
                road.show_strip(None)
        panels.append(("Optimum", optimum))
        live = {k for k in self._cache if any(k[0] == r.run_id for r in self.binding.runs())}
        self._cache = {k: v for k, v in self._cache.items() if k in live}
        title = f"P(dangerous): learned by {learner}, and the optimum"
        self._send_figure(tuple(key), panels, hopeless, limit, title)

    def _send_figure(self, key: tuple, panels, hopeless, limit: int, title: str) -> None:
        if key == self._figure_key:
            return
        wait = self._figure_sent + FIGURE_SECONDS - time.monotonic()
        if wait > 0:
            timer = threading.Timer(wait, self._redraw)  # draw it once the pause is over
            timer.daemon = True
            timer.start()
            return
        self._figure_key, self._figure_sent = key, time.monotonic()
        self.plot.figure = heatmap_figure(panels, hopeless, limit, title)

    def _waiting_text(self, label: str) -> str:
        if not self.binding.runs(label):
            return "no runs for these settings: press Train"
        return "training…"

    # -- the episodes, one step every STEP_SECONDS -------------------------------------------

    def _play(self) -> None:
        while not self._stop.wait(FRAME_SECONDS):
            if self.closed:
                return
            if not self.visible:
                continue
            now = time.monotonic()
            with self.lock:
                for road in self.roads.values():
                    road.frame(now)
                if now >= self._next_step and self.play_box.value:
                    self._next_step = now + STEP_SECONDS
                    for label, road in self.roads.items():
                        self._step(label, road, now)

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
        count = max(1, len(self.roads) or len(self.variants()))
        depth = (count - 1) * ROAD_SPACING
        centre = (EXIT_X / 2 - 0.3, -depth / 2 + 0.1, -0.3)
        distance = 7.2 + 0.7 * depth
        self.session.look_at(centre, (centre[0], centre[1] - 0.5 * distance, 0.85 * distance))

    def close(self) -> None:
        super().close()
        self._stop.set()

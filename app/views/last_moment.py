"""The Last Moment problem (section 2.1): stay in A, then jump to B at the very last step.

Each agent plays its learned greedy policy on two platforms, A and the trap B, with the time
left written above it and counted down by a row of lamps. The plot puts the learned P(jump in
A) against the remaining time beside the exact answers: backward induction for the time-aware
agent (jump only when one step is left), the best stochastic policy for the time-unaware one
(jump half of the time at T=2, never for T>2, the same at every remaining time).
"""

from __future__ import annotations

import functools
import threading
import time

import numpy as np
import plotly.graph_objects as go

from app.colors import VARIANT_COLORS
from app.views import view_title
from app.views.base import View
from tl_core import exact
from tl_core.describe import greedy_p_jump
from tl_core.envs.last_moment import JUMP, STATE_A, STATE_B, last_moment_model
from tl_core.time_limits import STANDARD, TIME_AWARE

STEP_SECONDS = 0.6
FRAME_SECONDS = 0.05
JUMP_SECONDS = 0.35
LANE_SPACING = 3.6  # between the variants' scenes, along y
PLATFORM_B_X = 3.0
TOP_A, TOP_B = 0.0, -0.5  # B is a pit
AGENT_RADIUS = 0.25
HOP_HEIGHT = 0.2
MAX_LAMPS = 8
UP = np.array([0.0, 0.0, 1.0])
LAMP_ON, LAMP_OFF = (250, 200, 40), (90, 90, 100)


# -- what is drawn, as plain functions (tested without a browser) ------------------------------


def learned_p_jump(tables: list[np.ndarray], time_aware: bool, time_limit: int) -> np.ndarray:
    """P(jump in A) per remaining time 1..T: each seed's greedy choice, averaged over seeds."""
    per_seed = [
        np.broadcast_to(greedy_p_jump(np.asarray(table), time_aware), (time_limit,))
        for table in tables
    ]
    return np.mean(per_seed, axis=0)


@functools.lru_cache(maxsize=64)
def exact_p_jump(kind: str, time_limit: int, gamma: float) -> np.ndarray:
    """The right answer per remaining time 1..T for a "ta", "standard" or "peb" agent.

    TA: the time-limited optimum (backward induction). Standard: the best stochastic policy
    without the time. PEB: the time-unlimited optimum (value iteration), never to jump for
    gamma > 1/2.
    """
    model = last_moment_model()
    if kind == "ta":
        return greedy_p_jump(exact.backward_induction(model, time_limit, gamma), True)
    if kind == "peb":
        q = exact.value_iteration(model, min(gamma, 0.999))
        return np.full(time_limit, float(greedy_p_jump(q, False)))
    optimum = exact.last_moment_time_unaware_optimum(model, time_limit, gamma)
    return np.full(time_limit, optimum.p_jump)


def exact_kind(time_aware: bool, peb: bool) -> str:
    return "ta" if time_aware else ("peb" if peb else "standard")


def greedy_action(table: np.ndarray, time_aware: bool, state: int, remaining: int) -> int:
    """The greedy action of a learned table in `state` with `remaining` steps left."""
    row = table[remaining, state] if time_aware else table[state]
    return int(np.argmax(row))


def episode_text(episode: Episode) -> str:
    """What is written above the agent: the time left, the last reward, the return so far."""
    if episode.last_reward is None:
        return f"remaining time {episode.remaining}\nstarts in A"
    reward = {1.0: "jumped: +1", 0.0: "stayed: 0", -1.0: "trapped: −1"}[episode.last_reward]
    head = "time is up" if episode.remaining == 0 else f"remaining time {episode.remaining}"
    return f"{head}\n{reward} · return {episode.total:+.0f}"


def p_jump_figure(curves: list[tuple[str, np.ndarray, np.ndarray]], time_limit: int) -> go.Figure:
    """Learned (solid) and exact (dashed) P(jump) per remaining time, one colour per agent."""
    figure = go.Figure()
    taus = np.arange(1, time_limit + 1)
    for label, learned, correct in curves:
        r, g, b = VARIANT_COLORS.get(label, (80, 80, 80))
        colour = f"rgb({r},{g},{b})"
        figure.add_trace(
            go.Scatter(
                x=taus,
                y=correct,
                name=f"{label}: exact",
                mode="lines+markers",
                line={"color": colour, "dash": "dash", "width": 2},
                marker={"symbol": "circle-open", "size": 11},
            )
        )
        if learned is not None:
            figure.add_trace(
                go.Scatter(
                    x=taus,
                    y=learned,
                    name=f"{label}: learned",
                    mode="lines+markers",
                    line={"color": colour, "width": 3},
                    marker={"size": 7},
                )
            )
    figure.update_layout(
        title={"text": "P(jump in A) by remaining time", "x": 0.5},
        xaxis={"title": "remaining time", "dtick": 1, "range": [0.5, time_limit + 0.5]},
        yaxis={"title": "P(jump)", "range": [-0.05, 1.05]},
        legend={"orientation": "h", "y": -0.25},
        margin={"l": 50, "r": 10, "t": 40, "b": 10},
        height=360,
        template="plotly_white",
    )
    return figure


# -- the scene ---------------------------------------------------------------------------------


def _box(x: float, y: float, z: float):
    import trimesh

    mesh = trimesh.creation.box(extents=(x, y, z))
    return mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32)


class Episode:
    """One agent's episode as it is played: state, steps left, return, where the marker is."""

    def __init__(self, time_limit: int) -> None:
        self.reset(time_limit, seed_index=0)

    def reset(self, time_limit: int, seed_index: int) -> None:
        self.time_limit, self.seed_index = time_limit, seed_index
        self.state, self.remaining, self.total = STATE_A, time_limit, 0.0
        self.last_reward: float | None = None
        self.finished_for = 0  # steps shown since the episode ended
        self.move: str | None = None  # "jump" or "hop" (a step in place), while under way
        self.move_started = 0.0


class Stage:
    """One agent's scene: platforms A and B, the agent, its remaining time and lamps."""

    def __init__(self, scene, name: str, label: str, y: float) -> None:
        self.scene, self.label, self.y = scene, label, y
        colour = VARIANT_COLORS.get(label, (200, 60, 60))
        self.a_centre = np.array([0.0, y, TOP_A])
        self.b_centre = np.array([PLATFORM_B_X, y, TOP_B])
        self.handles = [
            scene.add_box(
                f"{name}/platform_a",
                color=(120, 190, 130),
                dimensions=(1.4, 1.4, 0.3),
                position=(0.0, y, TOP_A - 0.15),
            ),
            scene.add_box(
                f"{name}/platform_b",
                color=(190, 70, 60),
                dimensions=(1.4, 1.4, 0.3),
                position=(PLATFORM_B_X, y, TOP_B - 0.15),
            ),
            scene.add_box(
                f"{name}/pit_walls",
                color=(120, 40, 35),
                dimensions=(1.6, 1.6, 0.1),
                position=(PLATFORM_B_X, y, TOP_B - 0.32),
            ),
            scene.add_label(
                f"{name}/label_a",
                "A",
                position=(0.0, y - 0.8, TOP_A - 0.3),
                anchor="top-center",
                font_screen_scale=1.3,
            ),
            scene.add_label(
                f"{name}/label_b",
                "B (trap: −1 per step)",
                position=(PLATFORM_B_X, y - 0.8, TOP_B - 0.3),
                anchor="top-center",
                font_screen_scale=1.1,
            ),
            scene.add_label(
                f"{name}/jump",
                "jump: +1",
                position=(PLATFORM_B_X / 2, y, 0.85),
                anchor="bottom-center",
                font_screen_scale=0.8,
            ),
        ]
        arc = np.array([self._arc_point(t) for t in np.linspace(0.0, 1.0, 17)])
        self.handles.append(
            scene.add_line_segments(
                f"{name}/jump_arc",
                np.stack([arc[:-1:2], arc[1::2]], axis=1).astype(np.float32),
                (110, 110, 110),
                thickness=0.025,
            )
        )
        self.title = scene.add_label(
            f"{name}/title", label, position=(-1.0, y, 0.1), anchor="center-right"
        )
        self.info = scene.add_label(
            f"{name}/info", "training…", anchor="bottom-center", font_screen_scale=1.0
        )
        self.agent = scene.add_icosphere(
            f"{name}/agent", radius=AGENT_RADIUS, color=colour, position=self.at(STATE_A)
        )
        lamp = _box(0.3, 0.3, 0.12)
        self.lamp_positions = np.array(
            [[-0.4 + 0.42 * i, y - 1.75, -0.1] for i in range(MAX_LAMPS)]
        )
        self.lamps = scene.add_batched_meshes_simple(
            f"{name}/lamps",
            vertices=lamp[0],
            faces=lamp[1],
            batched_wxyzs=np.tile([1.0, 0, 0, 0], (MAX_LAMPS, 1)),
            batched_positions=self.lamp_positions,
            batched_scales=np.ones(MAX_LAMPS, dtype=np.float32),
            batched_colors=np.tile(np.array(LAMP_OFF, dtype=np.uint8), (MAX_LAMPS, 1)),
            lod="off",
        )
        self.handles += [self.title, self.info, self.agent, self.lamps]
        self.handles.append(
            scene.add_label(
                f"{name}/lamps_label",
                "time left",
                position=tuple(self.lamp_positions[0] - [0.3, 0.0, 0.0]),
                anchor="center-right",
                font_screen_scale=0.8,
            )
        )
        self.episode = Episode(1)
        self._lamp_key: tuple | None = None
        self.place(self.at(STATE_A))

    def at(self, state: int) -> np.ndarray:
        centre = self.a_centre if state == STATE_A else self.b_centre
        return centre + AGENT_RADIUS * UP

    def _arc_point(self, t: float) -> np.ndarray:
        start, end = self.at(STATE_A), self.at(STATE_B)
        return start + (end - start) * t + [0.0, 0.0, 1.1 * np.sin(np.pi * t)]

    def place(self, position: np.ndarray) -> None:
        self.agent.position = tuple(position)
        self.info.position = tuple(position + (AGENT_RADIUS + 0.15) * UP)

    def show_lamps(self, time_limit: int, remaining: int) -> None:
        key = (time_limit, remaining)
        if key == self._lamp_key:
            return
        self._lamp_key = key
        scales = (np.arange(MAX_LAMPS) < time_limit).astype(np.float32)  # no lamps beyond T
        colours = np.tile(np.array(LAMP_OFF, dtype=np.uint8), (MAX_LAMPS, 1))
        colours[:remaining] = LAMP_ON
        self.lamps.batched_scales = scales
        self.lamps.batched_colors = colours

    def frame(self, now: float) -> None:
        """Move the marker along its jump, or hop in place for a step that stays."""
        episode = self.episode
        if episode.move is None:
            return
        t = min(1.0, (now - episode.move_started) / JUMP_SECONDS)
        if episode.move == "jump":
            self.place(self._arc_point(t))
        else:
            self.place(self.at(episode.state) + HOP_HEIGHT * np.sin(np.pi * t) * UP)
        if t >= 1.0:
            episode.move = None

    def set_visible(self, visible: bool) -> None:
        for handle in self.handles:
            handle.visible = visible

    def remove(self) -> None:
        for handle in self.handles:
            handle.remove()


class LastMomentView(View):
    id = "last-moment"
    title = view_title("last-moment")
    preset = "last-moment"
    time_limit_range = (1, MAX_LAMPS)
    compare_variants = (STANDARD, TIME_AWARE)
    summary = (
        "Two states: stay in A (reward 0) or jump to B (+1); B is a trap (−1 per step). "
        "Best: stay T−1 steps, jump at the last one, which needs the remaining time. "
        "Tabular Q-learning with random actions; the agents play their greedy policies."
    )

    def build(self) -> None:
        self.play_box = self.gui.add_checkbox("Play episodes", True)
        self.plot = self.gui.add_plotly(p_jump_figure([], int(self.config.time_limit)), aspect=1.2)
        self.stages: dict[str, Stage] = {}
        self._figure_key: tuple | None = None
        self._stop = threading.Event()
        self._next_step = 0.0
        self._player = threading.Thread(target=self._play, daemon=True)
        self._player.start()

    # -- layout -----------------------------------------------------------------------------

    def on_settings(self) -> None:
        with self.lock:
            labels = [variant.label for variant in self.variants()]
            for label in list(self.stages):
                if label not in labels:
                    self.stages.pop(label).remove()
            for index, label in enumerate(labels):
                stage = self.stages.get(label)
                if stage is None or stage.y != -index * LANE_SPACING:
                    if stage is not None:
                        stage.remove()
                    stage = Stage(self.scene, f"{self.root}/{label}", label, -index * LANE_SPACING)
                    stage.set_visible(self.visible)
                    self.stages[label] = stage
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
            label, agent = variant.label, variant
            tables = [table for _, table in self.tables(label)]
            learned = learned_p_jump(tables, agent.time_aware, limit) if tables else None
            correct = exact_p_jump(exact_kind(agent.time_aware, agent.peb), limit, gamma)
            curves.append((label, learned, correct))
            key.append((label, None if learned is None else tuple(learned.round(4))))
            stage = self.stages.get(label)
            if stage is not None and not tables:
                stage.title.text = label
                stage.info.text = self._waiting_text(label)
        if tuple(key) != self._figure_key:
            self._figure_key = tuple(key)
            self.plot.figure = p_jump_figure(curves, limit)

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
                for stage in self.stages.values():
                    stage.frame(now)
                if now >= self._next_step and self.play_box.value:
                    self._next_step = now + STEP_SECONDS
                    for label, stage in self.stages.items():
                        self._step(label, stage, now)

    def _step(self, label: str, stage: Stage, now: float) -> None:
        limit = int(self.config.time_limit)
        agent = self._agent_of(label)
        tables = self.tables(label)
        episode = stage.episode
        if agent is None or not tables:
            stage.info.text = self._waiting_text(label)
            stage.show_lamps(limit, limit)
            return
        if episode.time_limit != limit or episode.finished_for >= 1:
            episode.reset(limit, (episode.seed_index + 1) % len(tables))
            stage.place(stage.at(STATE_A))
        elif episode.remaining == 0:
            episode.finished_for += 1
        else:
            _, table = tables[episode.seed_index % len(tables)]
            action = greedy_action(table, agent.time_aware, episode.state, episode.remaining)
            if episode.state == STATE_A and action == JUMP:
                episode.state, episode.last_reward, episode.move = STATE_B, 1.0, "jump"
            else:
                episode.last_reward = 0.0 if episode.state == STATE_A else -1.0
                episode.move = "hop"
            episode.move_started = now
            episode.total += episode.last_reward
            episode.remaining -= 1
        seed, _ = tables[episode.seed_index % len(tables)]
        stage.title.text = f"{label}\nseed {seed}"
        stage.info.text = episode_text(episode)
        stage.show_lamps(limit, episode.remaining)

    # -- visibility and camera ---------------------------------------------------------------

    def on_visibility(self, visible: bool) -> None:
        with self.lock:
            for stage in self.stages.values():
                stage.set_visible(visible)
        if visible:
            self._aim()

    def _aim(self) -> None:
        count = max(1, len(self.stages) or len(self.variants()))
        depth = (count - 1) * LANE_SPACING
        centre = (PLATFORM_B_X / 2 - 0.4, -depth / 2 - 0.6, -0.3)
        distance = 4.6 + 0.55 * depth
        self.session.look_at(centre, (centre[0], centre[1] - 0.6 * distance, 0.8 * distance))

    def close(self) -> None:
        super().close()
        self._stop.set()

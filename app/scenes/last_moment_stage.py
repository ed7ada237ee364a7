"""One agent's stage in the Last Moment scene: platform A, the trap B, the agent, and a row of
lamps counting down the time left, animated from the `Episode` under way."""

from __future__ import annotations

import numpy as np

from app.colors import VARIANT_COLORS
from app.framing import box as box_corners
from app.framing import labels_of
from app.scenes.last_moment_episode import Episode
from app.scenes.meshes import box
from tl_core.envs.last_moment import STATE_A, STATE_B

JUMP_SECONDS = 0.35  # how long the animation of one step takes
PLATFORM_B_X = 3.0
TOP_A, TOP_B = 0.0, -0.5  # B is a pit
AGENT_RADIUS = 0.25
HOP_HEIGHT = 0.2
MAX_LAMPS = 8
UP = np.array([0.0, 0.0, 1.0])
LAMP_ON, LAMP_OFF = (250, 200, 40), (90, 90, 100)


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
        lamp = box(0.3, 0.3, 0.12)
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

    def framed(self) -> tuple[np.ndarray, tuple]:
        """What the camera must show of the stage: both platforms, the jump, lamps, labels."""
        low = (-0.8, self.y - 0.8, TOP_B - 0.4)
        high = (PLATFORM_B_X + 0.8, self.y + 0.8, 0.9)
        return np.concatenate([box_corners(low, high), self.lamp_positions]), labels_of(
            self.handles
        )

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

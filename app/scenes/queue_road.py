"""One agent's road in the Queue of Cars scene: the two lanes, the exit, the queue, the agent's
car and the crash, posed frame by frame from the `Drive` under way."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.colors import probability_colors
from app.framing import box as box_corners
from app.framing import labels_of
from app.scenes.meshes import box
from app.scenes.queue_drive import Drive
from tl_core.envs.queue_of_cars import N_SLOTS

MOVE_SECONDS = 0.4  # how long the animation of one step takes
SLOT = 1.2  # road length per slot
LANE = 0.8  # from the queue's lane to the oncoming one (+y)
EXIT_X = N_SLOTS * SLOT
CAR_COLOURS = [(90, 125, 185), (195, 160, 80), (95, 150, 110), (150, 105, 160)]
AGENT_COLOUR = (215, 35, 35)
ONCOMING_COLOUR = (240, 190, 30)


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
    """The wxyz quaternion of a turn by `angle` about the vertical."""
    return (float(np.cos(angle / 2)), 0.0, 0.0, float(np.sin(angle / 2)))


def _smooth(f: float) -> float:
    """Ease in and out (smoothstep) over f in [0, 1]."""
    return f * f * (3.0 - 2.0 * f)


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
        strip_vertices, strip_faces = box(SLOT * 0.92, 0.38, 0.04)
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
            vertices=strip_vertices,
            faces=strip_faces,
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

    def framed(self) -> tuple[np.ndarray, tuple]:
        """What the camera must show of the road: the road, the slots' strip, the labels."""
        low = (-1.2, self.strip_y - 0.2, 0.0)
        high = (EXIT_X + 0.8, self.y + LANE / 2 + 0.85, 0.5)
        return box_corners(low, high), labels_of(self.handles)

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
            colours = probability_colors(np.asarray(p_now))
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

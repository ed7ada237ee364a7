"""What the MuJoCo views share: a lane per variant, a policy player, labels and a speed slider.

Each variant shown gets a lane: its copy of the model (coloured in the variant's colour), a
label saying which agent it is and how far its training is, and whatever markers the view
adds. A copy with no policy to play (nothing stored, or training has not sent its first
snapshot) stands still in its first pose, and its label says why. A lane is two scene
frames: an anchor at the lane's offset, holding the labels and bars that stay put, and
inside it a world frame holding the model, its floor and its ghosts. A view that `follow`s
shifts each lane's world frame so its copy stays in sight however far it walks, like a
treadmill, each lane on its own (the PEB hopper may be a kilometre ahead of the standard
one that just fell and restarted).

All the browsers that play the same thing in a view share one simulation and one layer of
the server-level scene (`app.playback.stage_layer`): the live copies (and a view's
`decorate_shared` extras) are drawn once for all of them, under each browser's own lane
frames; a browser's own copy of a lane's model shows only while it replays.

The view's runs are the base class's (`default_seeds = 1`: a scene plays one policy per
variant, the first seed's newest snapshot); `redraw` hands new snapshots to the player, which
restarts the copy's episode with each at once.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from app.colors import VARIANT_COLORS
from app.exports import Table
from app.framing import Label as FramedLabel
from app.framing import Shot, box, direction
from app.mujoco_viser import MujocoScene
from app.playback.governor import GOVERNOR
from app.playback.player import MIRROR_HZ, PolicyPlayer
from app.playback.playing_copy import PlayingCopy
from app.playback.stage_layer import StageLayer, hidden_root
from app.views.base import View

LANE_GAP = 1.5  # metres between the copies along y
FOLLOW_SECONDS = 0.3  # how quickly a followed lane catches up with its copy
MARK_SPACING = 2.0  # metres between the distance marks on a lane's floor
MARKS = 9
SNAP_DISTANCE = 4.0  # a copy this far from the lane's centre restarted: jump, do not glide
FALLBACK_COLOR = (120, 120, 120)


def mix(a: Sequence[float], b: Sequence[float], amount: float) -> tuple[int, int, int]:
    """`a` moved `amount` (0..1) of the way to `b`, as RGB 0-255."""
    out = (1.0 - amount) * np.asarray(a, dtype=float) + amount * np.asarray(b, dtype=float)
    return tuple(round(float(c)) for c in out)  # type: ignore[return-value]


def metres(x: float, digits: int = 1) -> str:
    """A distance for a label, never "-0.0 m"."""
    return f"{round(float(x), digits) + 0.0:.{digits}f} m"


def painted_copies(colors: Sequence[Sequence[int]], amount: float):
    """A scene's `instance_colors`: each copy's geoms `mix`ed with its own colour (instances
    are copy-major). viser's client takes colours per instance only as a batched mesh is
    created, not as an update."""

    def instance_colors(group) -> np.ndarray:
        per_copy = [mix(group.color, color, max(amount, 0.0)) for color in colors]
        return np.repeat(np.array(per_copy, dtype=np.uint8), len(group.geoms), axis=0)

    return instance_colors


def variant_color(label: str) -> tuple[int, int, int]:
    return VARIANT_COLORS.get(label, FALLBACK_COLOR)


def paint(scene: MujocoScene, color: Sequence[int], amount: float) -> None:
    """Tint every moving geom of `scene` towards `color` (its own colour stays visible)."""
    if amount <= 0:
        return
    for group in scene.groups:
        group.handle.batched_colors = np.array(mix(group.color, color, amount), dtype=np.uint8)


class Lane:
    """One copy's place in the scene (see the module's docstring)."""

    def __init__(
        self,
        scene,
        name: str,
        copy: PlayingCopy,
        offset: Sequence[float],
        color: tuple[int, int, int],
        *,
        include_static: bool,
        tint: float,
        floor: tuple[float, float] | None,
        floor_width: float,
        label_position: Sequence[float],
        label_anchor: str,
    ) -> None:
        self.name, self.copy, self.color = name, copy, color
        self.handles: list[Any] = []
        self.scenes: list[MujocoScene] = []
        self.visible = True
        self._hidden: set[int] = set()  # items the view hides (a ghost before its first pose)
        self.anchor = self.add(scene.add_frame(name, show_axes=False, position=tuple(offset)))
        self.world_name = f"{name}/world"
        self.world = self.add(scene.add_frame(self.world_name, show_axes=False))
        self.live = self.add_scene(
            MujocoScene(scene, copy.model, f"{self.world_name}/live", include_static=include_static)
        )
        paint(self.live, color, tint)
        self.floor = self.marks = None
        self.floor_span, self.floor_width = floor, floor_width
        if floor is not None:
            low, high = floor
            self.floor = self.add(
                scene.add_grid(
                    f"{self.world_name}/floor",
                    width=high - low,
                    height=floor_width,
                    cell_size=0.5,
                    section_size=MARK_SPACING,
                    cell_color=mix(color, (255, 255, 255), 0.55),
                    section_color=mix(color, (60, 60, 60), 0.3),
                    plane_color=mix(color, (255, 255, 255), 0.85),
                    plane_opacity=1.0,
                    shadow_opacity=0.2,
                    position=((low + high) / 2, 0.0, 0.0),
                )
            )
            self.marks = [
                self.add(
                    scene.add_label(
                        f"{self.world_name}/mark{i}",
                        "",
                        position=(0.0, -floor_width / 2, 0.0),
                        anchor="top-center",
                        font_screen_scale=0.7,
                    )
                )
                for i in range(MARKS)
            ]
        self.label = self.add(
            scene.add_label(
                f"{name}/label",
                copy.label,
                position=tuple(label_position),
                anchor=label_anchor,  # type: ignore[arg-type]
            )
        )
        self.offset = np.asarray(offset, dtype=float)
        self.label_position = np.asarray(label_position, dtype=float)
        self.label_anchor = label_anchor
        self.follow_x = 0.0
        self.stage_frame: Any = None  # this browser's frame that shows a stage's layer
        self._marks_from: int | None = None
        self._floor_centre = 0.0
        self._text = ""
        self.place_marks()

    def add(self, handle):
        self.handles.append(handle)
        return handle

    def show_layer(self, scene, root: str | None, shared: bool) -> None:
        """Show a stage's shared content in this browser (`root`: a frame of its own of a
        layer's root beside its copy, if the layer has one per lane), or (not `shared`)
        this lane's own copy."""
        if self.stage_frame is not None:
            self.handles.remove(self.stage_frame)
            with contextlib.suppress(Exception):  # the browser may have gone
                self.stage_frame.remove()
            self.stage_frame = None
        if root is not None:
            self.stage_frame = self.add(scene.add_frame(root, show_axes=False))
            self.set_shown(self.stage_frame, True)
        self.set_shown(self.live, not shared)

    def add_scene(self, scene: MujocoScene) -> MujocoScene:
        self.scenes.append(scene)
        return scene

    @property
    def text(self) -> str:
        return self._text

    def set_text(self, text: str) -> None:
        if text != self._text:
            self._text = text
            self.label.text = text

    def framed_marks(self, low: float, high: float) -> list[FramedLabel]:
        """The distance marks under the floor's near edge, at `low` and `high` along x."""
        if self.marks is None:
            return []
        edge = -self.floor_width / 2
        return [
            FramedLabel(np.add(self.offset, (x, edge, 0.0)), "10 m", "top-center", 0.7)
            for x in (low, high)
        ]

    def framed_label(self) -> FramedLabel:
        """The lane's label as the camera must keep it in sight (world coordinates)."""
        return FramedLabel(self.offset + self.label_position, self._text, self.label_anchor)

    # -- following the copy along x (a treadmill per lane) ---------------------------------------

    def follow(self, x: float, elapsed: float) -> None:
        if abs(x - self.follow_x) > SNAP_DISTANCE:
            self.follow_x = x
        else:
            self.follow_x += (x - self.follow_x) * min(1.0, elapsed / FOLLOW_SECONDS)
        self.world.position = (-self.follow_x, 0.0, 0.0)
        if self.floor is not None and self.floor_span is not None:
            centre = MARK_SPACING * round(self.follow_x / MARK_SPACING)
            if centre != self._floor_centre:
                self._floor_centre = centre
                low, high = self.floor_span
                self.floor.position = (centre + (low + high) / 2, 0.0, 0.0)
        self.place_marks()

    def place_marks(self) -> None:
        """Distance marks every `MARK_SPACING` metres around where the lane is looking."""
        if self.marks is None or self.floor_span is None:
            return
        first = max(0, round(self.follow_x / MARK_SPACING) - MARKS // 2)
        if first == self._marks_from:
            return
        self._marks_from = first
        y = -self.floor_width / 2
        low, high = self.floor_span
        for i, mark in enumerate(self.marks):
            distance = (first + i) * MARK_SPACING
            mark.position = (distance, y, 0.0)
            mark.text = f"{distance:g} m"
            # a mark past the floor's end would float beside nothing (and out of the frame)
            on_floor = self._floor_centre + low <= distance <= self._floor_centre + high
            self.set_shown(mark, on_floor)

    # -- life cycle -----------------------------------------------------------------------------

    def set_visible(self, visible: bool) -> None:
        self.visible = visible
        for scene in self.scenes:
            scene.set_visible(visible and id(scene) not in self._hidden)
        for handle in self.handles:
            handle.visible = visible and id(handle) not in self._hidden

    def set_shown(self, item, shown: bool) -> None:
        """Show or hide one of the lane's scenes or handles (while the lane is visible)."""
        if shown:
            self._hidden.discard(id(item))
        else:
            self._hidden.add(id(item))
        if isinstance(item, MujocoScene):
            item.set_visible(shown and self.visible)
        else:
            item.visible = shown and self.visible

    def remove(self) -> None:
        with contextlib.suppress(Exception):  # the browser may have gone
            for scene in self.scenes:
                scene.remove()
            for handle in reversed(self.handles):
                handle.remove()


class MujocoView(View):
    """A view that plays each variant's newest policy in a live MuJoCo scene."""

    default_seeds = 1
    lane_step: ClassVar[tuple[float, float, float]] = (0.0, LANE_GAP, 0.0)
    follow: ClassVar[bool] = False  # keep each copy in sight as it moves along x
    tint: ClassVar[float] = 0.6  # how much of the variant's colour the model's geoms take
    include_static: ClassVar[bool] = True  # the model's own world geoms (floor, walls, rail)
    floor: ClassVar[tuple[float, float] | None] = None  # x range of a lane floor drawn instead
    floor_width: ClassVar[float] = 1.2
    label_position: ClassVar[tuple[float, float, float]] = (0.0, 0.0, 1.8)
    label_stagger: ClassVar[tuple[float, float, float]] = (0.0, 0.0, 0.0)  # lane i: i times
    label_anchor: ClassVar[str] = "bottom-center"
    # the camera: seen from this elevation and azimuth (degrees), each lane's `lane_box` in
    # sight (lane coordinates: the copy starts at the origin)
    view_angle: ClassVar[tuple[float, float]] = (25.0, 0.0)
    lane_box: ClassVar[tuple[tuple[float, float, float], tuple[float, float, float]]] = (
        (-1.0, -0.6, 0.0),
        (1.0, 0.6, 1.6),
    )
    restart_delay: ClassVar[float] = 0.5  # real seconds a final pose stays before the restart
    sync_restarts: ClassVar[bool] = False
    keep_seconds: ClassVar[float] = 0.0  # how much of each episode's end is kept for replays
    speed_range: ClassVar[tuple[float, float]] = (0.1, 2.0)

    # -- what a view defines --------------------------------------------------------------------

    def play_time_limit(self) -> int:
        """The time limit the scene plays under (the training one unless a view says)."""
        return int(self.config.time_limit)

    def build_controls(self) -> None:
        """Add the view's own controls (after the speed slider)."""

    def decorate(self, lane: Lane) -> None:
        """Add the view's own markers to a new lane."""

    def on_layout(self) -> None:
        """After the lanes were (re)built and decorated, before the player starts."""

    def status_lines(self, copy: PlayingCopy) -> list[str]:
        """Lines under the variant's name on its label."""
        return []

    def shown_box(self) -> tuple[Sequence[float], Sequence[float]]:
        """What the camera shows of each lane (the class's `lane_box` unless it grows)."""
        return self.lane_box

    def decorate_shared(self, scene, root: str, handles: list[Any]) -> dict[str, Any]:
        """Add what a stage's browsers share besides their copies, under `root` in the
        server-level `scene` (at the view's origin: a view that does not `follow`), each
        handle to `handles`: named things the stage's leading browser updates (see
        `shared_extras`)."""
        return {}

    def on_display(self, shared: bool) -> None:
        """The lanes now show their stage's shared layer, or (False) their own copies."""

    def extra_labels(self, lane: Lane) -> list[FramedLabel]:
        """The view's own labels of `lane` the camera must keep in sight."""
        return []

    def on_step(self, lane: Lane, reward: float, terminated: bool, truncated: bool, info) -> None:
        """After each step of `lane`'s copy (the player's thread: keep it cheap)."""

    def on_episode_end(self, lane: Lane) -> None:
        """When `lane`'s copy finished an episode (its final state still in `copy.data`)."""

    def on_episode_start(self, lane: Lane) -> None:
        """After `lane`'s copy was reset."""

    def on_frame(self, elapsed: float) -> None:
        """After each frame (about 50 a second)."""

    def on_overlay(self) -> None:
        """About 10 times a second, after the labels were refreshed."""

    # -- the machinery --------------------------------------------------------------------------

    def build(self) -> None:
        low, high = self.speed_range
        self.speed_slider = self.gui.add_slider("Speed (× real time)", low, high, 0.05, 1.0)
        self.speed_slider.on_update(lambda _event: self._apply_speed())
        self.playing_note = self.gui.add_markdown("*scene:* starting")
        self.player: PolicyPlayer | None = None
        self.lanes: list[Lane] = []
        self.playing_seeds: dict[str, int] = {}  # copy label -> the seed of the run it plays
        self._layout: tuple | None = None
        self._framed_text = 0  # the labels' size the camera was last fitted to
        self._stage_frame: Any = None  # this browser's frame that shows a stage's layer
        self.build_controls()

    def _apply_speed(self) -> None:
        value = self.speed_slider.value
        low, high = self.speed_range
        if isinstance(value, int | float) and self.player is not None:
            self.player.set_speed(min(max(float(value), low), high))

    def on_settings(self) -> None:
        variants = self.variants()
        layout = (
            tuple((v.label, v.time_aware) for v in variants),
            self.config.env_id,
            self.play_time_limit(),
            repr(sorted(self.config.env_kwargs.items())),
        )
        with self.lock:
            if layout != self._layout:
                self._layout = layout
                self._rebuild(layout[0])
            self._offer_snapshots()
        if self.visible:
            self.aim()

    def _rebuild(self, copies: tuple[tuple[str, bool], ...]) -> None:
        if self.player is not None:
            self.player.close()
        for lane in self.lanes:
            lane.remove()
        self._drop_stage_frame()
        self.player, self.lanes = None, []
        value = self.speed_slider.value
        player = PolicyPlayer(
            self.config.env_id,
            copies,
            self.play_time_limit(),
            env_kwargs=self.config.env_kwargs,
            hidden=self.config.hidden_sizes,
            speed=float(value) if isinstance(value, int | float) else 1.0,
            restart_delay=self.restart_delay,
            sync_restarts=self.sync_restarts,
            keep_seconds=self.keep_seconds,
            hold_untrained=True,
        )
        step = np.asarray(self.lane_step, dtype=float)
        lanes = [
            Lane(
                self.scene,
                f"{self.root}/lane{copy.index}",
                copy,
                step * copy.index,
                variant_color(copy.label),
                include_static=self.include_static,
                tint=self.tint,
                floor=self.floor,
                floor_width=self.floor_width,
                label_position=np.add(
                    self.label_position, np.multiply(self.label_stagger, copy.index)
                ),
                label_anchor=self.label_anchor,
            )
            for copy in player.copies
        ]
        self.lanes = lanes
        for lane in lanes:
            self.decorate(lane)
            lane.set_visible(self.visible)
        self.on_layout()
        player.attach([lane.live for lane in lanes])
        player.on_step = lambda copy, *args: self.on_step(lanes[copy.index], *args)
        player.on_episode_end = lambda copy: self.on_episode_end(lanes[copy.index])
        player.on_episode_start = lambda copy: self.on_episode_start(lanes[copy.index])
        player.on_frame = self._frame
        player.on_overlay = self._overlay
        player.atomic, player.flush = self.client.atomic, self.client.flush
        server = self.session.shared
        if server is not None:
            player.share(
                self.root,
                self._build_layer,
                self._display_layer,
                atomic=server.atomic,
                flush=server.flush,
                mirror_hz=None if self.follow else MIRROR_HZ,  # a treadmill moves every frame
            )
        self.player = player
        player.set_playing(self.visible)
        player.start()

    def _build_layer(self, stage_id: int) -> StageLayer:
        """The shared layer of this view's stage `stage_id`, in the server-level scene (on
        the clock's thread, by the first browser of the stage). A view that does not follow
        its copies has them all in one scene (a frame's poses: a message per kind of geom,
        however many lanes); a treadmill moves each lane's world frame on its own, so a
        following view has a scene in each."""
        scene = self.session.shared.scene
        handles: list[Any] = []
        if self.follow:
            roots = [
                hidden_root(scene, f"{lane.world_name}/s{stage_id}", handles) for lane in self.lanes
            ]
            scenes = [
                MujocoScene(
                    scene, lane.copy.model, f"{root}/live", include_static=self.include_static
                )
                for root, lane in zip(roots, self.lanes, strict=True)
            ]
            for live, lane in zip(scenes, self.lanes, strict=True):
                paint(live, lane.color, self.tint)
            return StageLayer(roots, scenes, {}, handles)
        root = hidden_root(scene, f"{self.root}/s{stage_id}", handles)
        live = MujocoScene(
            scene,
            self.lanes[0].copy.model,
            f"{root}/live",
            offsets=[lane.offset for lane in self.lanes],
            include_static=self.include_static,
            instance_colors=painted_copies([lane.color for lane in self.lanes], self.tint),
        )
        return StageLayer([root], [live], self.decorate_shared(scene, root, handles), handles)

    def _display_layer(self, layer: StageLayer | None) -> None:
        """Show the stage's layer in this browser (frames of its own of the layer's roots),
        or the lanes' own copies (None)."""
        per_lane = self.follow  # see `_build_layer`
        for index, lane in enumerate(self.lanes):
            root = layer.roots[index] if layer is not None and per_lane else None
            lane.show_layer(self.scene, root, layer is not None)
        self._drop_stage_frame()
        if layer is not None and not per_lane:
            self._stage_frame = self.scene.add_frame(
                layer.roots[0], show_axes=False, visible=self.visible
            )
        self.on_display(layer is not None)

    def _drop_stage_frame(self) -> None:
        if self._stage_frame is not None:
            with contextlib.suppress(Exception):  # the browser may have gone
                self._stage_frame.remove()
            self._stage_frame = None

    def shared_extras(self) -> dict[str, Any] | None:
        """The stage's shared extras (`decorate_shared`) for this browser to update: while
        it leads the stage (None otherwise: another browser updates them, or there are
        none)."""
        player = self.player
        if player is None or player.layer is None or not player.leads:
            return None
        return player.layer.extras

    def _frame(self, elapsed: float) -> None:
        if self.follow:
            for lane in self.lanes:
                lane.follow(float(lane.copy.drawn.xpos[1][0]), elapsed)
        self.on_frame(elapsed)

    def _overlay(self) -> None:
        compact = self.session.portrait()  # a phone: the panel's note says the rest
        for lane in self.lanes:
            lines = self.label_lines(lane.copy)
            lane.set_text(
                "\n".join(lines[:1] if compact else [*lines, *self.status_lines(lane.copy)])
            )
        note = "*playing:* " + "; ".join(self.title_line(lane.copy) for lane in self.lanes)
        busy = GOVERNOR.note(1.0 / self.player.frame_seconds) if self.player else ""
        if busy:
            note += f"  \n*{busy}*"
        if note != self.playing_note.content:
            self.playing_note.content = note
        self.on_overlay()
        if self.visible:
            self._reframe_if_labels_changed()

    def label_lines(self, copy: PlayingCopy) -> list[str]:
        """The first lines of a lane's label: what `title_line` says, in short lines (a
        label's width costs the scene's size)."""
        if copy.untrained:
            return [f"{copy.label}:", self.waiting_text(copy.label)]
        seed = self.playing_seeds.get(copy.label)
        lines = [copy.label if seed is None else f"{copy.label} (seed {seed})"]
        lines.append(f"policy after {copy.policy_step:,} steps")
        stand_in = self.stand_ins.get(copy.label)
        return lines if stand_in is None else [*lines, f"({stand_in.short()})"]

    def title_line(self, copy: PlayingCopy) -> str:
        if copy.untrained:
            return f"{copy.label}: {self.waiting_text(copy.label)}"
        seed = self.playing_seeds.get(copy.label)
        of_seed = "" if seed is None else f" (seed {seed})"
        line = f"{copy.label}{of_seed}: policy after {copy.policy_step:,} training steps"
        stand_in = self.stand_ins.get(copy.label)
        return line if stand_in is None else f"{line} ({stand_in.short()})"

    def _offer_snapshots(self) -> None:
        if self.player is None:
            return
        for label in dict.fromkeys(copy.label for copy in self.player.copies):
            runs = self.snapshots(label)
            if runs:
                run = runs[0]
                self.playing_seeds[label] = run.spec.seed
                self.player.set_policy(
                    label, run.arrays, run.snapshot_step, key=(run.run_id, run.snapshot_step)
                )
            else:
                self.playing_seeds.pop(label, None)
                self.player.set_policy(label, None)

    def redraw(self) -> None:
        self._offer_snapshots()

    def shot(self) -> Shot:
        """Every lane's box and labels, seen from `view_angle`."""
        low, high = (np.asarray(corner, dtype=float) for corner in self.shown_box())
        lanes = self.lanes
        offsets = [lane.offset for lane in lanes] or [np.zeros(3)]
        points = np.concatenate([box(low + offset, high + offset) for offset in offsets])
        labels = [
            label for lane in lanes for label in (lane.framed_label(), *self.extra_labels(lane))
        ]
        return Shot(points, direction(*self.view_angle), tuple(labels), self.covers())

    def aim(self) -> None:
        self._framed_text = self._label_text_size()
        self.session.frame(self.shot())

    def _label_text_size(self) -> int:
        """The longest line and the lines of the lanes' labels, together (what their size
        on the screen grows with)."""
        lines = [lane.text.split("\n") for lane in self.lanes]
        return max((max(map(len, text)) + 4 * len(text) for text in lines), default=0)

    def _reframe_if_labels_changed(self) -> None:
        size = self._label_text_size()
        if abs(size - self._framed_text) > 3:  # not for each digit of a step count
            self._framed_text = size
            self.session.reframe(self.shot())

    def on_visibility(self, visible: bool) -> None:
        with self.lock:
            for lane in self.lanes:
                lane.set_visible(visible)
            if self._stage_frame is not None:
                self._stage_frame.visible = visible
            if self.player is not None:
                self.player.set_playing(visible)
        if visible and self.lanes:
            self.aim()

    def export_table(self) -> Table:
        """Each lane: its agent, the run's seed and the policy's training steps, its current
        episode and how its last one ended (x and the targets reached where the task reports
        them)."""
        rows = []
        for lane in list(self.lanes):
            copy, end = lane.copy, lane.copy.last_end
            last: tuple = (None,) * 5
            if end is not None:
                how = "terminated" if end.terminated else "time limit"
                info = end.info
                last = (end.steps, how, end.episode_return, info.get("x_position"))
                last += (info.get("targets_reached"),)
            seed, info = self.playing_seeds.get(copy.label), copy.info
            now = (copy.policy_step, copy.time_limit, copy.episodes, copy.step)
            now += (info.get("x_position"), info.get("targets_reached"))
            rows.append((copy.label, seed, *now, *last))
        columns = ("agent", "seed", "policy_step", "time_limit", "episodes", "step", "x", "targets")
        ended = ("last_steps", "last_ended_by", "last_return", "last_final_x", "last_targets")
        return Table.of(columns + ended, rows)

    def close(self) -> None:
        super().close()
        if self.player is not None:
            self.player.close()

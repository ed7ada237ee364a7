"""The policy player: copies of one environment played by their policies in real time.

A `PolicyPlayer` belongs to one view in one browser. It holds one environment per copy shown
(one copy per variant: "TA", "Standard", ...), built with `tl_core.envs.factory.make_env` so a
time-aware policy sees its remaining-time feature, and a thread that, while the view is
visible, steps every copy with its numpy policy (`NumpyActorCritic.act`, no torch per step) so
that simulated time runs at real time x `speed`, and poses the copies' `MujocoScene`s
`frame_hz` times a second. Between two environment steps the drawn pose is interpolated, so
slow motion stays smooth. Episodes restart when they end (terminated or truncated), after
`restart_delay` seconds of real time in which a body that fell (terminated) goes on falling,
motors off, and one stopped by the time limit (truncated) stays as it was; with
`sync_restarts` every copy waits for the others, so they start their episodes together.

A newer policy snapshot (`set_policy`) takes over at once: the copy (with `sync_restarts`,
every copy) starts a fresh episode with it at the next step, so a stored policy plays from the
first frame and a new one never waits for a long episode to end. Until a run has a snapshot a
copy has a freshly initialised policy (`untrained_policy`, and `PlayingCopy.untrained` says
so); with `hold_untrained` it stands still in its first pose instead of playing it.

Hooks, all called on the clock's thread with the player's lock held (so they must not wait for
the view's lock, nor for anything slow: every player waits meanwhile): `on_step(copy, reward,
terminated, truncated, info)` after each step, `on_episode_end(copy)` with the final state
still in `copy.data`, `on_episode_start(copy)` after a reset, `on_frame(elapsed)` after each
frame is sent and `on_overlay()` at `overlay_hz`, for the text and markers a view draws over
the scene. With `atomic` and `flush` set (the browser's `client.atomic` and `client.flush`) a
frame's messages, the hooks' included, leave together as one websocket message as soon as the
frame is drawn. That also keeps a classroom fast: a frame wakes the server's event loop twice,
not once per message (a wake-up from another thread costs a system call and a hand-over of the
GIL).

Every started player is played by one thread, `CLOCK` (see `app.playback.clock`), at the
share of its frame rate that `GOVERNOR` allows (see `app.playback.governor`). Players that
play the same thing share one simulation (see `app.playback.sharing`). With `share(build,
on_display)` they also share what they draw: the stage's leader poses one layer of nodes in
the server-level scene for all of them (`app.playback.stage_layer`), and the other players,
which then draw nothing, mirror it only `mirror_hz` times a second, enough for their hooks and
labels. `on_display(layer)` tells the view which to show: the stage's layer, or (None) the
player's own scenes, which a replay and an unshared player draw into.

`replay_last(seconds, speed)` pauses the live episodes and plays the end of every copy's last
finished episode again (slowly, say), from the states recorded while it ran (`keep_seconds`;
see `app.playback.replay`).
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import mujoco

from app.mujoco_viser import MujocoScene
from app.playback.clock import CLOCK
from app.playback.governor import GOVERNOR
from app.playback.playing_copy import (
    CopyHook,
    EpisodeEnd,
    PlayingCopy,
    StepHook,
    input_size,
    interpolable,
    untrained_policy,
)
from app.playback.replay import clip_length, replayed_pose
from app.playback.sharing import STAGES, Published, Stage, mirror_copy, publish, report
from app.playback.stage_layer import LayerBuilder, StageLayer
from tl_core.agents.policy import NumpyActorCritic

log = logging.getLogger(__name__)

FRAME_HZ = 50.0
OVERLAY_HZ = 4.0
MIRROR_HZ = 10.0  # frames a second of a player that mirrors a shared layer (draws nothing)
MAX_FRAME_SECONDS = 0.1  # real time simulated at most per frame: a stalled thread never races


class PolicyPlayer:
    """Plays copies of one environment with their policies and streams their poses.

    Players that play the same thing (the same environment, copies, time limit, speed and
    policy snapshots: a class of browsers on one view) share one simulation: the first of them
    that is playing steps the environments (the leader), the others copy its copies' state each
    frame and fire their own hooks from it, so the cost of the physics does not grow with the
    number of browsers. A player that takes over as leader (the old one stopped) starts fresh
    episodes.
    """

    def __init__(
        self,
        env_id: str,
        copies: Sequence[tuple[str, bool]],
        time_limit: int,
        *,
        env_kwargs: Mapping[str, Any] | None = None,
        hidden: Sequence[int] = (64, 64),
        speed: float = 1.0,
        frame_hz: float = FRAME_HZ,
        overlay_hz: float = OVERLAY_HZ,
        keep_seconds: float = 0.0,
        restart_delay: float = 0.0,
        sync_restarts: bool = False,
        hold_untrained: bool = False,
        seed: int = 0,
    ) -> None:
        """`copies`: (label, time_aware) of each copy, in the order of their scenes."""
        if not copies:
            raise ValueError("a player needs at least one copy")
        self.copies = [
            PlayingCopy(
                index,
                label,
                env_id,
                time_limit,
                time_aware,
                env_kwargs,
                tuple(hidden),
                keep_seconds,
            )
            for index, (label, time_aware) in enumerate(copies)
        ]
        self.dt = self.copies[0].dt
        self.speed = float(speed)
        self.frame_seconds = 1.0 / frame_hz
        self.overlay_seconds = 1.0 / overlay_hz
        self.restart_delay = float(restart_delay)
        self.sync_restarts = sync_restarts
        self.hold_untrained = hold_untrained
        self.seed = int(seed)
        self.interpolate = interpolable(self.copies[0].model)
        self.scenes: list[MujocoScene] = []
        self.frames = 0  # frames sent
        self.replaying = False
        self._replay_cursor = 0.0  # steps into the clip
        self._replay_length = 0  # steps of the clip
        self._replay_speed = 1.0
        self._debt = 0.0  # simulated seconds owed to real time, less than one step
        self._since_overlay = float("inf")
        self._lock = threading.RLock()
        self._playing = threading.Event()
        self._closed = threading.Event()
        self._started = False
        self._last_frame: float | None = None
        self._next_frame = 0.0
        self.on_step: StepHook | None = None
        self.on_episode_end: CopyHook | None = None
        self.on_episode_start: CopyHook | None = None
        self.on_frame: Callable[[float], None] | None = None
        self.on_overlay: Callable[[], None] | None = None
        # The browser's `client.atomic` and `client.flush`: a frame leaves whole, at once.
        self.atomic: Callable[[], contextlib.AbstractContextManager] | None = None
        self.flush: Callable[[], None] | None = None
        self._config_key = (
            env_id,
            tuple(copies),
            int(time_limit),
            repr(sorted(dict(env_kwargs or {}).items())),
            tuple(hidden),
            float(keep_seconds),
            float(restart_delay),
            bool(sync_restarts),
            bool(hold_untrained),
            int(seed),
        )
        self.following: PolicyPlayer | None = None  # the leader this player mirrors
        self.published: Published | None = None  # this player's state, for its mirrors
        self._drawn_poses: list | None = None
        # sharing what it draws (see `share`)
        self._build_layer: LayerBuilder | None = None
        self._share_tag: str | None = None
        self.on_display: Callable[[StageLayer | None], None] | None = None
        self.display: StageLayer | None = None  # the layer shown (None: this player's scenes)
        self.layer: StageLayer | None = None  # its stage's layer, shown or not
        self.leads = True  # this player stepped its own simulation in its last frame
        self.mirror_seconds = 1.0 / MIRROR_HZ
        self.shared_atomic: Callable[[], contextlib.AbstractContextManager] | None = None
        self.shared_flush: Callable[[], None] | None = None
        for copy in self.copies:
            self._begin_episode(copy)

    # -- set up and control (any thread) ------------------------------------------------------

    def attach(self, scenes: Sequence[MujocoScene]) -> None:
        """One scene per copy, or one scene whose offsets hold every copy."""
        if len(scenes) not in (1, len(self.copies)) or (
            len(scenes) == 1 and len(scenes[0].offsets) != len(self.copies)
        ):
            raise ValueError("give one scene per copy, or one scene with an offset per copy")
        with self._lock:
            self.scenes = list(scenes)

    def share(
        self,
        tag: str,
        build_layer: LayerBuilder,
        on_display: Callable[[StageLayer | None], None],
        *,
        atomic: Callable[[], contextlib.AbstractContextManager] | None = None,
        flush: Callable[[], None] | None = None,
        mirror_hz: float | None = MIRROR_HZ,
    ) -> None:
        """Share what this player draws with the players of its stage (those with the same
        `tag`, e.g. the view, that play the same thing): `build_layer(stage_id)` builds the
        stage's layer when the stage has none; `on_display(layer)` is called whenever the
        player switches between showing a layer and its own scenes (None); `atomic` and
        `flush` are the server-level scene's (a frame's shared poses leave whole, at once).
        `mirror_hz`: the frame rate while it mirrors a layer (None: the full rate, for a view
        whose every frame moves something of the browser's own)."""
        with self._lock:
            self._share_tag, self._build_layer, self.on_display = tag, build_layer, on_display
            self.shared_atomic, self.shared_flush = atomic, flush
            self.mirror_seconds = self.frame_seconds if mirror_hz is None else 1.0 / mirror_hz

    def start(self) -> None:
        if not self._started:
            self._started = True
            CLOCK.add(self)

    def set_playing(self, playing: bool) -> None:
        if playing:
            self._playing.set()
            CLOCK.wake()
        else:
            self._playing.clear()

    @property
    def playing(self) -> bool:
        return self._playing.is_set() and not self._closed.is_set()

    def set_speed(self, speed: float) -> None:
        self.speed = max(0.0, float(speed))

    def set_policy(
        self,
        label: str,
        arrays: Mapping[str, Any] | None,
        step: int | None = None,
        key: Any = None,
    ) -> bool:
        """Play this snapshot (None: an untrained policy) in a fresh episode of `label`'s
        copies, from their next step on; `key` names the snapshot (default: the arrays'
        identity), so offering the same one again changes nothing. Returns whether anything
        changed."""
        key = None if arrays is None else (id(arrays) if key is None else key)
        changed = False
        for copy in self.copies:
            if copy.label != label:
                continue
            with self._lock:
                upcoming = copy.offered_policy
            if key == upcoming:
                continue
            if arrays is None:
                policy = untrained_policy(copy.obs_size, copy.action, copy.hidden)
            else:
                policy = NumpyActorCritic.from_arrays(dict(arrays))
                if input_size(policy) != copy.obs_size or policy.action.size != copy.action.size:
                    raise ValueError(
                        f"the {label} snapshot takes {input_size(policy)} inputs, "
                        f"the environment gives {copy.obs_size}"
                    )
            with self._lock:
                copy.pending = (key, None if arrays is None else step, policy)
            changed = True
        return changed

    def replay_last(self, seconds: float = 1.0, speed: float = 0.25) -> bool:
        """Replay the last `seconds` of every copy's last finished episode at `speed` x real
        time (live play pauses meanwhile). False if no copy has finished an episode yet."""
        with self._lock:
            length = clip_length(self.copies, seconds, self.dt)
            if length is None:
                return False
            self._replay_length = length
            self._replay_cursor = 0.0
            self._replay_speed = float(speed)
            self.replaying = True
        return True

    def close(self) -> None:
        self._closed.set()
        STAGES.leave(self)
        CLOCK.remove(self)  # after a frame in progress, if any, has ended
        with self._lock:
            for copy in self.copies:
                copy.close()

    # -- the clock's work ------------------------------------------------------------------------

    def tick(self, now: float) -> float | None:
        """The clock's call: play a frame if one is due. Returns when the next one is due
        (None: not playing, or stopped for good)."""
        if self._closed.is_set():
            return None
        if not self._playing.is_set():
            self._last_frame = None
            return None
        if now < self._next_frame:
            return self._next_frame
        if self.leads and self._last_frame is not None:
            GOVERNOR.frame_late(now - self._next_frame)
        scale = GOVERNOR.scale  # the share of its own rate it plays at: all browsers alike
        longest = 2 * max(self.frame_seconds, self.mirror_seconds) / scale
        last = self._last_frame
        elapsed = 0.0 if last is None else min(now - last, max(MAX_FRAME_SECONDS, longest))
        self._last_frame = now
        try:
            self.frame(elapsed)
        except Exception:  # a browser that went away mid-frame, or a bug: stop playing
            if not self._closed.is_set():
                log.exception("the policy player stopped")
            self._closed.set()
            return None
        mirroring = self.display is not None and not self.leads
        period = (self.mirror_seconds if mirroring else self.frame_seconds) / scale
        # the first frame after a start or a pause sets the cadence; later ones keep it
        start = now if last is None else self._next_frame
        self._next_frame = max(start + period, now)
        return self._next_frame

    def frame(self, elapsed: float) -> None:
        """Advance by `elapsed` seconds of real time and send one frame (the thread's work;
        tests call it directly)."""
        # A mirror of a shared layer sends nothing of its own but its overlay: outside overlay
        # frames it skips the browser's atomic block and flush, each a wake-up of the server's
        # event loop (what little a hook sends then, such as a ghost, goes out unbatched).
        quiet = (
            self.display is not None
            and not self.leads
            and self._since_overlay + elapsed < self.overlay_seconds
        )
        batched = self.atomic is not None and not quiet
        atomic = self.atomic() if batched else contextlib.nullcontext()
        shared_atomic = (  # the leader's (as of its last frame): it draws the layer
            self.shared_atomic()
            if self.shared_atomic is not None and self.leads
            else contextlib.nullcontext()
        )
        with self._lock, atomic, shared_atomic:
            stage = STAGES.join(self, self._stage_key(), self._build_layer)
            leader = STAGES.leader(self, stage)
            self.leads = leader is self
            shared = None
            if self.leads:
                if self.following is not None:  # taking over: the mirrored state has no env
                    self.following = None
                    for copy in self.copies:
                        self._begin_episode(copy)
                self.advance(elapsed)
            else:
                shared = leader.published
                if shared is not None:
                    self._mirror(leader, shared)
                self._advance_replay(elapsed)
            self._show(stage)
            if self.leads and stage.layer is not None:  # live, even while this one replays
                self._draw(stage.layer.scenes, live=True)
            if self.display is None:
                poses = shared.poses if shared is not None and not self.replaying else None
                self._draw(self.scenes, poses)
            elif not self.leads and self.mirror_seconds == self.frame_seconds:
                self.drawn_states()  # what a treadmill follows, nothing sent
            elif not self.leads:
                for copy in self.copies:
                    copy.shown_step = copy.step
            if self.leads:
                self.published = publish(self.copies, self._debt, self._drawn_poses)
            self.frames += 1
            if self.on_frame is not None:
                self.on_frame(elapsed)
            self._since_overlay += elapsed
            if self.on_overlay is not None and self._since_overlay >= self.overlay_seconds:
                self._since_overlay = 0.0
                self.on_overlay()
        if self.flush is not None and not quiet:
            self.flush()
        if self.shared_flush is not None and self.leads and self._build_layer is not None:
            self.shared_flush()

    def _show(self, stage: Stage) -> None:
        """Show the stage's layer, or this player's own scenes while it replays (a replay is
        one browser's) or when its stage shares none."""
        self.layer = stage.layer
        layer = None if self.replaying else stage.layer
        if layer is not self.display:
            self.display = layer
            if self.on_display is not None:
                self.on_display(layer)

    # -- simulation ----------------------------------------------------------------------------

    def _advance_replay(self, elapsed: float) -> None:
        if self.replaying:
            self._replay_cursor += elapsed * self._replay_speed / self.dt
            if self._replay_cursor >= self._replay_length:
                self.replaying = False

    def advance(self, elapsed: float) -> int:
        """Simulate `elapsed` seconds of real time; returns the steps taken per copy. While
        this player replays, it replays instead (and steps nothing), unless it shares its
        stage: the others' play goes on."""
        with self._lock:
            if self.replaying:
                self._advance_replay(elapsed)
                if self._build_layer is None:
                    return 0
            self._take_new_policies()
            for copy in self.copies:
                if copy.finished:
                    copy.hold -= elapsed
            self._restart_ready()
            self._debt += elapsed * self.speed
            steps = int(self._debt / self.dt)
            self._debt -= steps * self.dt
            for _ in range(steps):
                for copy in self.copies:
                    if self._holds(copy):
                        continue
                    if not copy.finished:
                        self._step(copy)
                    elif copy.falling:
                        copy.fall()
                self._restart_ready()
            return steps

    def _step(self, copy: PlayingCopy) -> None:
        action = copy.policy.act(copy.obs)
        copy.previous_qpos[:] = copy.data.qpos
        obs, reward, terminated, truncated, info = copy.env.step(action)
        copy.obs, copy.info = obs, info
        copy.step += 1
        copy.shown_step = copy.step
        copy.episode_return += float(reward)
        copy.record()
        copy.step_log.append(
            (copy.episodes, copy.step, float(reward), bool(terminated), bool(truncated), info, obs)
        )
        if self.on_step is not None:
            self.on_step(copy, float(reward), bool(terminated), bool(truncated), info)
        if terminated or truncated:
            copy.last_end = EpisodeEnd(copy.step, bool(terminated), copy.episode_return, info)
            copy.last_tail = list(copy.tail)
            copy.finished, copy.hold = True, self.restart_delay
            copy.previous_qpos[:] = copy.data.qpos
            if self.on_episode_end is not None:
                self.on_episode_end(copy)

    def _holds(self, copy: PlayingCopy) -> bool:
        """The copy stands still: it has no policy to play, and the player holds those."""
        return self.hold_untrained and copy.untrained

    def _take_new_policies(self) -> None:
        """Copies offered a new snapshot start a fresh episode with it (all of them, when
        their restarts are synchronised)."""
        renewed = [copy for copy in self.copies if copy.pending is not None]
        if renewed and self.sync_restarts:
            renewed = self.copies
        for copy in renewed:
            self._begin_episode(copy)

    def _restart_ready(self) -> None:
        finished = [copy for copy in self.copies if copy.finished]
        if self.sync_restarts:
            playing = [copy for copy in self.copies if not self._holds(copy)]
            if len(finished) == len(playing) and all(c.hold <= 0 for c in finished):
                for copy in finished:
                    self._begin_episode(copy)
            return
        for copy in finished:
            if copy.hold <= 0:
                self._begin_episode(copy)

    def _begin_episode(self, copy: PlayingCopy) -> None:
        if copy.pending is not None:
            copy.policy_key, copy.policy_step, copy.policy = copy.pending
            copy.pending = None
        seed = self.seed + copy.index if copy.episodes == 0 else None
        copy.obs, copy.info = copy.env.reset(seed=seed)
        copy.episodes += 1
        copy.step = copy.shown_step = 0
        copy.episode_return = 0.0
        copy.finished, copy.hold = False, 0.0
        copy.previous_qpos[:] = copy.data.qpos
        copy.tail.clear()
        copy.record()
        if self.on_episode_start is not None:
            self.on_episode_start(copy)

    # -- mirroring a leader ---------------------------------------------------------------------

    def _stage_key(self) -> tuple:
        """What this player plays: players with the same key share one simulation."""
        offered = tuple(copy.offered_policy for copy in self.copies)
        return (self._share_tag, self._config_key, round(self.speed, 4), offered)

    def _mirror(self, leader: PolicyPlayer, shared: Published) -> None:
        """Take the leader's published state, and fire this player's hooks for what
        happened since the last frame."""
        joined = self.following is not leader
        self.following = leader
        self._debt = shared.debt
        for mine, theirs in zip(self.copies, shared.copies, strict=True):
            report(mine, mirror_copy(mine, theirs, joined), self)

    # -- drawing --------------------------------------------------------------------------------

    def drawn_states(self, live: bool = False) -> list[mujoco.MjData]:
        """Each copy's pose for this frame: replayed (unless `live`), or between its last two
        steps."""
        with self._lock:
            states = []
            fraction = min(1.0, self._debt / self.dt) if self.interpolate else 1.0
            for copy in self.copies:
                if self.replaying and copy.last_tail and not live:
                    cursor, length = self._replay_cursor, self._replay_length
                    states.append(replayed_pose(copy, cursor, length, self.interpolate))
                    continue
                copy.shown_step = copy.step
                if (copy.finished and not copy.falling) or fraction >= 1.0:
                    states.append(copy.pose())
                else:
                    qpos = copy.previous_qpos + fraction * (copy.data.qpos - copy.previous_qpos)
                    states.append(copy.pose(qpos))
            return states

    def _draw(
        self, scenes: Sequence[MujocoScene], poses: list | None = None, live: bool = False
    ) -> None:
        """Pose `scenes` (this player's own, or its stage's layer): from this player's
        states (`live`: the live ones, even during a replay), or from a leader's `poses` (the
        same model in scenes built alike gives the same poses)."""
        if poses is None or len(poses) != len(scenes):
            states = self.drawn_states(live)
            if len(scenes) == 1 and len(self.copies) > 1:
                poses = [scenes[0].poses(states)]
            else:
                poses = [scene.poses([state]) for scene, state in zip(scenes, states, strict=True)]
        else:
            for copy in self.copies:
                copy.shown_step = copy.step
        for scene, scene_poses in zip(scenes, poses, strict=True):
            scene.send(scene_poses)
        if live or not self.replaying:
            self._drawn_poses = poses

"""Policies playing live in MuJoCo scenes: the engine behind the dashboard's MuJoCo views.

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

A newer policy snapshot (`set_policy`) is taken at the copy's next episode start, never in the
middle of an episode. Until a run has a snapshot a copy plays a freshly initialised policy
(`untrained_policy`), and `PlayingCopy.untrained` says so.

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

Every started player is played by one thread, `CLOCK` (see `PlayerClock`).

`replay_last(seconds, speed)` pauses the live episodes and plays the end of every copy's last
finished episode again (slowly, say), from the states recorded while it ran (`keep_seconds`).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from app.mujoco_viser import MujocoScene
from tl_core.agents.policy import ActionSpec, NumpyActorCritic
from tl_core.envs.factory import make_env

log = logging.getLogger(__name__)

FRAME_HZ = 50.0
OVERLAY_HZ = 4.0
MAX_FRAME_SECONDS = 0.1  # real time simulated at most per frame: a stalled thread never races
STEP_LOG = 512  # steps a leader keeps for the players that mirror it
UNTRAINED_SEED = 0


@functools.lru_cache(maxsize=16)
def _untrained_arrays(
    obs_size: int, action: ActionSpec, hidden: tuple[int, ...]
) -> dict[str, np.ndarray]:
    from tl_core.agents.normalization import RunningNormalizer
    from tl_core.agents.policy import ActorCritic

    model = ActorCritic(obs_size, action, hidden)
    return model.numpy_policy(
        model.initial_row(UNTRAINED_SEED), RunningNormalizer(obs_size)
    ).arrays()


def untrained_policy(
    obs_size: int, action: ActionSpec, hidden: tuple[int, ...] = (64, 64)
) -> NumpyActorCritic:
    """A freshly initialised policy, as PPO starts (torch is only used to build it, once)."""
    return NumpyActorCritic.from_arrays(_untrained_arrays(obs_size, action, tuple(hidden)))


def input_size(policy: NumpyActorCritic) -> int:
    return int(policy.policy_weights[0][0].shape[0])


@dataclass(frozen=True)
class EpisodeEnd:
    """How a copy's last episode ended."""

    steps: int
    terminated: bool  # True: the task ended it (a fall); False: the time limit did
    episode_return: float
    info: Mapping[str, Any]


@dataclass(frozen=True)
class RecordedState:
    step: int
    qpos: np.ndarray
    mocap_pos: np.ndarray


class PlayingCopy:
    """One copy of the environment, the policy that plays it, and where its episode stands."""

    def __init__(
        self,
        index: int,
        label: str,
        env_id: str,
        time_limit: int,
        time_aware: bool,
        env_kwargs: Mapping[str, Any] | None,
        hidden: tuple[int, ...],
        keep_seconds: float,
    ) -> None:
        self.index, self.label, self.time_aware = index, label, time_aware
        self.time_limit = int(time_limit)
        self.env = make_env(env_id, time_limit, time_aware, env_kwargs)
        unwrapped = self.env.unwrapped
        self.model: mujoco.MjModel = unwrapped.model
        self.data: mujoco.MjData = unwrapped.data
        self.dt = float(unwrapped.dt)
        self.frame_skip = int(getattr(unwrapped, "frame_skip", 1))
        self.obs_size = int(self.env.observation_space.shape[0])
        self.action = ActionSpec.from_space(self.env.action_space)
        self.hidden = tuple(hidden)
        self.drawn = mujoco.MjData(self.model)  # what is on screen: interpolated or replayed
        self.policy = untrained_policy(self.obs_size, self.action, self.hidden)
        self.policy_key: Any = None  # the snapshot played (None: untrained)
        self.policy_step: int | None = None  # training steps behind the policy; None: untrained
        self.pending: tuple[Any, int | None, NumpyActorCritic] | None = None  # the next one
        self.obs = np.zeros(self.obs_size)
        self.step = 0  # steps taken in the current episode
        self.episodes = 0  # episodes started
        self.episode_return = 0.0
        self.info: Mapping[str, Any] = {}
        self.last_end: EpisodeEnd | None = None
        self.finished = False  # the episode ended and the copy waits to restart
        self.hold = 0.0  # real seconds the final pose stays before the restart
        self.previous_qpos = self.data.qpos.copy()
        self.tail: deque[RecordedState] = deque(maxlen=round(keep_seconds / self.dt) + 1)
        self.last_tail: list[RecordedState] = []  # the end of the last finished episode
        self.shown_step = 0  # the step on screen (the replayed one during a replay)
        # (episode, step, reward, terminated, truncated, info, obs) of the last steps, for
        # players that mirror this copy (see PolicyPlayer: shared simulations)
        self.step_log: deque[tuple] = deque(maxlen=STEP_LOG)
        self.seen: tuple[int, int] = (0, 0)  # a mirror's (episode, step) already reported

    @property
    def untrained(self) -> bool:
        return self.policy_key is None

    @property
    def falling(self) -> bool:
        """The task ended the episode (a fall): the body keeps falling until the restart."""
        return self.finished and self.last_end is not None and self.last_end.terminated

    def fall(self) -> None:
        """One step of physics with the motors off, outside the episode (no reward, no
        observation): what a fallen body does while its final moments stay on screen."""
        self.previous_qpos[:] = self.data.qpos
        self.data.ctrl[:] = 0.0
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)

    @property
    def remaining(self) -> int:
        """Steps left before the time limit, for the step on screen."""
        return self.time_limit - self.shown_step

    def pose(self, qpos: np.ndarray | None = None, mocap_pos: np.ndarray | None = None):
        """`drawn` with these positions (default: the current state), its geoms placed."""
        self.drawn.qpos[:] = self.data.qpos if qpos is None else qpos
        if self.model.nmocap:
            self.drawn.mocap_pos[:] = self.data.mocap_pos if mocap_pos is None else mocap_pos
        mujoco.mj_kinematics(self.model, self.drawn)
        return self.drawn

    def record(self) -> None:
        mocap = self.data.mocap_pos.copy() if self.model.nmocap else np.zeros((0, 3))
        self.tail.append(RecordedState(self.step, self.data.qpos.copy(), mocap))

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.env.close()


def _interpolable(model: mujoco.MjModel) -> bool:
    """Positions can be blended linearly (no quaternions of free or ball joints)."""
    kinds = set(np.asarray(model.jnt_type).tolist())
    return not kinds & {int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)}


MIRRORED = (
    "step",
    "episodes",
    "episode_return",
    "info",
    "last_end",
    "finished",
    "hold",
    "policy",
    "policy_key",
    "policy_step",
    "obs",
    "last_tail",
)
MIRROR_LOG = 32  # steps of the leader's log a mirror looks at each frame


@dataclass(frozen=True)
class Published:
    debt: float
    copies: list[dict[str, Any]]
    poses: list | None


_STAGES_LOCK = threading.Lock()
_STAGES: dict[tuple, list[PolicyPlayer]] = {}  # players that play the same thing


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
        self.seed = int(seed)
        self.interpolate = _interpolable(self.copies[0].model)
        self.scenes: list[MujocoScene] = []
        self.frames = 0  # frames sent
        self.replaying = False
        self._replay_cursor = 0.0
        self._replay_length = 0
        self._replay_speed = 1.0
        self._debt = 0.0  # simulated seconds owed to real time, less than one step
        self._since_overlay = float("inf")
        self._lock = threading.RLock()
        self._playing = threading.Event()
        self._closed = threading.Event()
        self._started = False
        self._last_frame: float | None = None
        self._next_frame = 0.0
        self.on_step: Callable[[PlayingCopy, float, bool, bool, Mapping[str, Any]], None] | None
        self.on_step = None
        self.on_episode_end: Callable[[PlayingCopy], None] | None = None
        self.on_episode_start: Callable[[PlayingCopy], None] | None = None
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
            int(seed),
        )
        self._stage: tuple | None = None
        self.following: PolicyPlayer | None = None
        self.published: Published | None = None
        self._drawn_poses: list | None = None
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
        """Play this snapshot (None: an untrained policy) from the next episode of `label`'s
        copies on; `key` names the snapshot (default: the arrays' identity), so offering the
        same one again changes nothing. Returns whether anything changed."""
        key = None if arrays is None else (id(arrays) if key is None else key)
        changed = False
        for copy in self.copies:
            if copy.label != label:
                continue
            with self._lock:
                upcoming = copy.pending[0] if copy.pending is not None else copy.policy_key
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
        steps = max(1, round(seconds / self.dt))
        with self._lock:
            if not any(copy.last_tail for copy in self.copies):
                return False
            self._replay_length = min(steps, max(len(copy.last_tail) for copy in self.copies) - 1)
            self._replay_cursor = 0.0
            self._replay_speed = float(speed)
            self.replaying = True
        return True

    def close(self) -> None:
        self._closed.set()
        self._leave_stage()
        CLOCK.remove(self)  # after a frame in progress, if any, has ended
        with self._lock:
            for copy in self.copies:
                copy.close()

    # -- the clock's work ------------------------------------------------------------------------

    def _tick(self, now: float) -> float | None:
        """The clock's call: play a frame if one is due. Returns when the next one is due
        (None: not playing, or stopped for good)."""
        if self._closed.is_set():
            return None
        if not self._playing.is_set():
            self._last_frame = None
            return None
        if now < self._next_frame:
            return self._next_frame
        last = self._last_frame
        elapsed = 0.0 if last is None else min(now - last, MAX_FRAME_SECONDS)
        self._last_frame = now
        try:
            self.frame(elapsed)
        except Exception:  # a browser that went away mid-frame, or a bug: stop playing
            if not self._closed.is_set():
                log.exception("the policy player stopped")
            self._closed.set()
            return None
        self._next_frame = max(self._next_frame + self.frame_seconds, now)
        return self._next_frame

    def frame(self, elapsed: float) -> None:
        """Advance by `elapsed` seconds of real time and send one frame (the thread's work;
        tests call it directly)."""
        atomic = self.atomic() if self.atomic is not None else contextlib.nullcontext()
        with self._lock, atomic:
            leader = self._leader()
            shared = None
            if leader is self:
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
            poses = shared.poses if shared is not None and not self.replaying else None
            self._draw(poses)
            if leader is self:
                self._publish()
            self.frames += 1
            if self.on_frame is not None:
                self.on_frame(elapsed)
            self._since_overlay += elapsed
            if self.on_overlay is not None and self._since_overlay >= self.overlay_seconds:
                self._since_overlay = 0.0
                self.on_overlay()
        if self.flush is not None:
            self.flush()

    # -- simulation ----------------------------------------------------------------------------

    def _advance_replay(self, elapsed: float) -> None:
        if self.replaying:
            self._replay_cursor += elapsed * self._replay_speed / self.dt
            if self._replay_cursor >= self._replay_length:
                self.replaying = False

    def advance(self, elapsed: float) -> int:
        """Simulate `elapsed` seconds of real time; returns the steps taken per copy. While
        this player replays, it replays instead (and steps nothing)."""
        with self._lock:
            if self.replaying:
                self._advance_replay(elapsed)
                return 0
            for copy in self.copies:
                if copy.finished:
                    copy.hold -= elapsed
            self._restart_ready()
            self._debt += elapsed * self.speed
            steps = int(self._debt / self.dt)
            self._debt -= steps * self.dt
            for _ in range(steps):
                for copy in self.copies:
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

    def _restart_ready(self) -> None:
        finished = [copy for copy in self.copies if copy.finished]
        if self.sync_restarts:
            if len(finished) == len(self.copies) and all(c.hold <= 0 for c in finished):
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

    # -- sharing one simulation between players -------------------------------------------------

    def _stage_key(self) -> tuple:
        offered = tuple(
            copy.pending[0] if copy.pending is not None else copy.policy_key for copy in self.copies
        )
        return (self._config_key, round(self.speed, 4), offered)

    def _leader(self) -> PolicyPlayer:
        """The player whose simulation this one shows this frame (itself, or a mirror's)."""
        key = self._stage_key()
        with _STAGES_LOCK:
            if key != self._stage:
                self._leave_stage_locked()
                _STAGES.setdefault(key, []).append(self)
                self._stage = key
            members = _STAGES[key]
            for member in members:
                if member is self or (member.playing and member.following is None):
                    return member
        return self

    def _leave_stage(self) -> None:
        with _STAGES_LOCK:
            self._leave_stage_locked()

    def _leave_stage_locked(self) -> None:
        if self._stage is not None:
            members = _STAGES.get(self._stage, [])
            if self in members:
                members.remove(self)
            if not members:
                _STAGES.pop(self._stage, None)
            self._stage = None

    def _publish(self) -> None:
        """What the players that mirror this one read: a snapshot of every copy's state and
        the poses just drawn, swapped in whole, so they never wait for this player's lock."""
        copies = []
        for copy in self.copies:
            state = {name: getattr(copy, name) for name in MIRRORED}
            state["qpos"], state["qvel"] = copy.data.qpos.copy(), copy.data.qvel.copy()
            state["mocap_pos"] = copy.data.mocap_pos.copy() if copy.model.nmocap else None
            state["previous_qpos"] = copy.previous_qpos.copy()
            state["log"] = tuple(copy.step_log)[-MIRROR_LOG:]
            copies.append(state)
        self.published = Published(self._debt, copies, self._drawn_poses)

    def _mirror(self, leader: PolicyPlayer, shared: Published) -> None:
        """Take the leader's published state, and fire this player's hooks for what
        happened since the last frame."""
        joined = self.following is not leader
        self.following = leader
        self._debt = shared.debt
        for mine, theirs in zip(self.copies, shared.copies, strict=True):
            was_finished, episodes = mine.finished, mine.episodes
            mine.data.qpos[:] = theirs["qpos"]
            mine.data.qvel[:] = theirs["qvel"]
            if theirs["mocap_pos"] is not None:
                mine.data.mocap_pos[:] = theirs["mocap_pos"]
            mine.previous_qpos[:] = theirs["previous_qpos"]
            for name in MIRRORED:
                setattr(mine, name, theirs[name])
            log = [entry for entry in theirs["log"] if entry[:2] > mine.seen]
            mine.seen = (mine.episodes, mine.step)
            new_episode = joined or mine.episodes != episodes
            ended_now = mine.finished and not was_finished and not new_episode
            missed_end = new_episode and not joined and not was_finished
            self._report(mine, log, new_episode, ended_now, missed_end)

    def _report(
        self, copy: PlayingCopy, log: list, started: bool, ended: bool, missed_end: bool
    ) -> None:
        """A mirror's hooks: the end it missed, the steps since its last frame, the start."""
        if missed_end and copy.last_tail and self.on_episode_end is not None:
            live = copy.data.qpos.copy()
            copy.data.qpos[:] = copy.last_tail[-1].qpos
            self.on_episode_end(copy)
            copy.data.qpos[:] = live
        if started and self.on_episode_start is not None:
            self.on_episode_start(copy)
        if self.on_step is not None:
            obs = copy.obs
            for _, _, reward, terminated, truncated, info, step_obs in log:
                copy.obs = step_obs
                self.on_step(copy, reward, terminated, truncated, info)
            copy.obs = obs
        if ended and self.on_episode_end is not None:
            self.on_episode_end(copy)

    # -- drawing --------------------------------------------------------------------------------

    def drawn_states(self) -> list[mujoco.MjData]:
        """Each copy's pose for this frame: replayed, or between its last two steps."""
        with self._lock:
            states = []
            fraction = min(1.0, self._debt / self.dt) if self.interpolate else 1.0
            for copy in self.copies:
                if self.replaying and copy.last_tail:
                    states.append(self._replayed(copy))
                    continue
                copy.shown_step = copy.step
                if (copy.finished and not copy.falling) or fraction >= 1.0:
                    states.append(copy.pose())
                else:
                    qpos = copy.previous_qpos + fraction * (copy.data.qpos - copy.previous_qpos)
                    states.append(copy.pose(qpos))
            return states

    def _replayed(self, copy: PlayingCopy) -> mujoco.MjData:
        """The replayed pose: the clip ends at every copy's final state together."""
        tail = copy.last_tail
        position = len(tail) - 1 - self._replay_length + self._replay_cursor
        position = min(max(position, 0.0), len(tail) - 1.0)
        low = int(position)
        high = min(low + 1, len(tail) - 1)
        fraction = position - low if self.interpolate else 0.0
        a, b = tail[low], tail[high]
        copy.shown_step = b.step if fraction > 0.5 else a.step
        qpos = a.qpos + fraction * (b.qpos - a.qpos)
        return copy.pose(qpos, b.mocap_pos if fraction > 0.5 else a.mocap_pos)

    def _draw(self, poses: list | None = None) -> None:
        """Pose the scenes: from this player's states, or from a leader's `poses` (the same
        model in scenes built alike gives the same poses)."""
        if poses is None or len(poses) != len(self.scenes):
            states = self.drawn_states()
            if len(self.scenes) == 1 and len(self.copies) > 1:
                poses = [self.scenes[0].poses(states)]
            else:
                poses = [
                    scene.poses([state]) for scene, state in zip(self.scenes, states, strict=True)
                ]
        else:
            for copy in self.copies:
                copy.shown_step = copy.step
        for scene, scene_poses in zip(self.scenes, poses, strict=True):
            scene.send(scene_poses)
        self._drawn_poses = poses


class PlayerClock:
    """One thread plays every started player, each at its own frame rate.

    One thread rather than one per browser: with 30 browsers, 30 threads contending for the
    GIL with the server's event loop (which sends every frame) cost a third of the frames.
    A frame is short (a few simulation steps and a pose message), so one thread keeps up.
    """

    def __init__(self) -> None:
        self._players: list[PolicyPlayer] = []
        self._lock = threading.Lock()
        self._frame_lock = threading.Lock()  # held while a frame plays: `remove` waits for it
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None

    def add(self, player: PolicyPlayer) -> None:
        with self._lock:
            self._players.append(player)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="player-clock", daemon=True)
                self._thread.start()
        self.wake()

    def remove(self, player: PolicyPlayer) -> None:
        with self._lock:
            if player in self._players:
                self._players.remove(player)
        # A frame of this player in progress ends first (bounded, as a frame that waits on
        # the caller would otherwise never end).
        if threading.current_thread() is not self._thread and self._frame_lock.acquire(timeout=2):
            self._frame_lock.release()

    def wake(self) -> None:
        self._wake.set()

    def _run(self) -> None:
        while True:
            self._wake.clear()  # before the round: a wake-up during it is not lost
            with self._lock:
                players = list(self._players)
            due: list[float] = []
            for player in players:
                with self._frame_lock:
                    next_frame = player._tick(time.monotonic())
                if next_frame is not None:
                    due.append(next_frame)
            wait = min(due) - time.monotonic() if due else 0.5
            if wait > 0:
                self._wake.wait(wait)


CLOCK = PlayerClock()

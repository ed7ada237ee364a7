"""One copy of an environment that a policy plays: its MuJoCo state, its policy and where its
episode stands.

A copy is built with `tl_core.envs.factory.make_env`, so a time-aware policy sees its
remaining-time feature. Until a run has a snapshot a copy plays a freshly initialised policy
(`untrained_policy`), and `PlayingCopy.untrained` says so. A copy records the states of its
current episode's last `keep_seconds`, for a replay of the end of its last finished one.
"""

from __future__ import annotations

import contextlib
import functools
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from tl_core.agents.policy import ActionSpec, NumpyActorCritic
from tl_core.envs.factory import make_env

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


def interpolable(model: mujoco.MjModel) -> bool:
    """Positions can be blended linearly (no quaternions of free or ball joints)."""
    kinds = set(np.asarray(model.jnt_type).tolist())
    return not kinds & {int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)}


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
        # players that mirror this copy (see app.playback.sharing)
        self.step_log: deque[tuple] = deque(maxlen=STEP_LOG)
        self.seen: tuple[int, int] = (0, 0)  # a mirror's (episode, step) already reported

    @property
    def untrained(self) -> bool:
        return self.policy_key is None

    @property
    def offered_policy(self) -> Any:
        """The key of the snapshot this copy plays from its next episode on."""
        return self.pending[0] if self.pending is not None else self.policy_key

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


StepHook = Callable[[PlayingCopy, float, bool, bool, Mapping[str, Any]], None]
CopyHook = Callable[[PlayingCopy], None]

"""The environments of a seed group, stepped as one batch.

A group of seeds of one configuration trains `n_envs` environments per seed. `GroupEnvs`
steps all of them with one call and presents them in one layout, member after member:
row `m * n_envs + j` is environment j of member m, seeded `seed_m + j`. So an environment
sees the same seeds and actions whichever group it is stepped in.

Two backends, the same contract:

- `envpool`: EnvPool's C++ implementation of Gymnasium's v5 MuJoCo tasks (one worker
  thread), for the tasks in `ENVPOOL_TASKS`, whose agreement with Gymnasium's own
  `tests/test_envpool_alignment.py` checks. It runs near MuJoCo's physics rate.
- `gymnasium`: Gymnasium's environments (`tl_core.envs.factory.make_env`), stepped one after
  another: every other task (our own environments among them) and machines without EnvPool.

Episodes reset in the step that ends them: the observation returned is the next episode's
first one, and the ended episode's last observation is in `final_observations` (EnvPool
resets in the *next* step instead, so the ended environments are reset here at once, by id).
The remaining-time feature of a time-aware agent is appended here, from each environment's
elapsed steps, with `tl_core.time_limits.remaining_time_feature` on both backends.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from tl_core.agents.ppo_config import ENV_BACKENDS as BACKENDS
from tl_core.envs.factory import make_env
from tl_core.time_limits import remaining_time_feature

# Gymnasium's v5 tasks that EnvPool steps for us; tests/test_envpool_alignment.py checks each.
ENVPOOL_TASKS = frozenset(
    {
        "Hopper-v5",
        "Walker2d-v5",
        "HalfCheetah-v5",
        "Ant-v5",
        "Humanoid-v5",
        "HumanoidStandup-v5",
        "InvertedPendulum-v5",
        "InvertedDoublePendulum-v5",
        "Swimmer-v5",
        "Reacher-v5",
    }
)


@functools.cache
def envpool_available() -> bool:
    try:
        import envpool  # noqa: F401
    except ImportError:
        return False
    return True


def resolve_backend(backend: str, env_id: str, env_kwargs: Mapping[str, Any] | None) -> str:
    """The backend that steps `env_id`: "auto" takes EnvPool where it has the task."""
    if backend not in BACKENDS:
        raise ValueError(f"env_backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    envpool_can = env_id in ENVPOOL_TASKS and not env_kwargs and envpool_available()
    if backend == "auto":
        return "envpool" if envpool_can else "gymnasium"
    if backend == "envpool" and not envpool_can:
        why = (
            "EnvPool is not installed"
            if not envpool_available()
            else f"EnvPool does not step {env_id!r} with options {dict(env_kwargs or {})}"
        )
        raise ValueError(f"env_backend=envpool: {why}")
    return backend


@dataclass
class StepResult:
    observations: np.ndarray  # (envs, obs): the next episode's first one where one ended
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_observations: dict[int, np.ndarray]  # env row -> last observation of its episode


class GroupEnvs:
    def __init__(
        self,
        env_id: str,
        seeds: Sequence[int],
        n_envs: int,
        time_limit: int,
        time_aware: bool,
        env_kwargs: Mapping[str, Any] | None = None,
        backend: str = "auto",
    ) -> None:
        self.env_id = env_id
        self.seeds = [int(s) for s in seeds]
        self.n_envs = n_envs
        self.time_limit = time_limit
        self.time_aware = time_aware
        self.backend = resolve_backend(backend, env_id, env_kwargs)
        self.size = len(self.seeds) * n_envs
        self.env_seeds = [seed + j for seed in self.seeds for j in range(n_envs)]
        probe = make_env(env_id, time_limit, time_aware, env_kwargs)  # fails here, clearly
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        probe.close()
        self._elapsed = np.zeros(self.size, dtype=np.int64)
        if self.backend == "envpool":
            import envpool

            self._pool = envpool.make_gymnasium(
                env_id,
                num_envs=self.size,
                batch_size=self.size,
                env_seed=self.env_seeds,
                num_threads=1,
                # the limit is applied here, not by EnvPool: at its own limit EnvPool reports
                # a truncation even where the task terminated in that same step
                max_episode_steps=min(time_limit + 1, 2**31 - 1),
            )
            self._envs: list[gym.Env] = []
            self._envpool_calls = _EnvPoolCalls(self._pool, self.size)
        else:
            self._envs = [make_env(env_id, time_limit, False, env_kwargs) for _ in range(self.size)]
        box = isinstance(self.single_action_space, gym.spaces.Box)
        self._low = self.single_action_space.low if box else None
        self._high = self.single_action_space.high if box else None

    def _with_time(self, observations: np.ndarray, rows=slice(None)) -> np.ndarray:
        observations = np.asarray(observations, dtype=np.float64)
        if not self.time_aware:
            return observations
        feature = remaining_time_feature(self._elapsed[rows], self.time_limit)
        return np.concatenate([observations, feature[:, None]], axis=1)

    def reset(self) -> np.ndarray:
        """First observations of every environment, each seeded with its own seed."""
        self._elapsed[:] = 0
        if self.backend == "envpool":
            observations, info = self._pool.reset()
            order = _row_order(info, self.size)
            observations = observations if order is None else observations[order]
        else:
            pairs = zip(self._envs, self.env_seeds, strict=True)
            observations = np.stack([env.reset(seed=seed)[0] for env, seed in pairs])
        return self._with_time(observations)

    def step(self, actions: np.ndarray) -> StepResult:
        if self._low is not None:
            actions = np.clip(actions, self._low, self._high)
        if self.backend == "envpool":
            observations, rewards, terminated, env_ids = self._envpool_calls.step(actions)
            order = _row_order({"env_id": env_ids}, self.size)
            if order is not None:
                observations, rewards, terminated = (
                    np.asarray(x)[order] for x in (observations, rewards, terminated)
                )
        else:
            pairs = zip(self._envs, self._env_actions(actions), strict=True)
            results = [env.step(a) for env, a in pairs]
            observations = np.stack([r[0] for r in results])
            rewards = np.array([r[1] for r in results], dtype=np.float64)
            terminated = np.array([r[2] for r in results], dtype=bool)
            truncated = np.array([r[3] for r in results], dtype=bool)
        self._elapsed += 1
        observations = self._with_time(observations)
        terminated = np.asarray(terminated, dtype=bool)
        if self.backend == "envpool":
            truncated = self._elapsed >= self.time_limit
        truncated = np.asarray(truncated, dtype=bool) & ~terminated
        ended = np.flatnonzero(terminated | truncated)
        finals = {}
        if len(ended):
            finals = {int(row): observations[row].copy() for row in ended}
            self._elapsed[ended] = 0
            observations[ended] = self._with_time(self._reset_rows(ended), ended)
        rewards = np.asarray(rewards, np.float64)
        return StepResult(observations, rewards, terminated, truncated, finals)

    def _env_actions(self, actions: np.ndarray):
        if self._low is None:
            return [int(a) for a in actions]
        return np.asarray(actions, dtype=np.float32)

    def _reset_rows(self, rows: np.ndarray) -> np.ndarray:
        if self.backend == "envpool":
            observations, info = self._pool.reset(np.asarray(rows, dtype=np.int32))
            order = _row_order(info, len(rows), rows)
            return observations if order is None else observations[order]
        return np.stack([self._envs[row].reset()[0] for row in rows])

    def close(self) -> None:
        if self.backend == "envpool":
            self._pool.close()
        for env in self._envs:
            env.close()


class _EnvPoolCalls:
    """`step` as EnvPool's own `send` and `recv` compute it, on its C++ calls directly: its
    Python layer rebuilds its configuration dictionary and the batch's structure on every
    call, about a third of a seed group's per-step Python work."""

    def __init__(self, pool: Any, size: int) -> None:
        self._pool = pool
        ids = np.arange(size, dtype=np.int32)
        self._ids = {"env_id": ids, "players.env_id": pool._infer_players_env_id({"env_id": ids})}
        self._action_keys = list(pool._action_keys)  # the order its C++ side takes them in
        keys = list(pool._state_keys)
        self._obs, self._reward, self._done, self._trunc, self._env_id = (
            keys.index(key) for key in ("obs", "reward", "done", "trunc", "info:env_id")
        )

    def step(self, actions: np.ndarray):
        """Observations, rewards, terminations (done and not EnvPool's truncation, as its
        Gymnasium layer has it) and env ids of every environment after `actions`."""
        values = {**self._ids, "action": np.array(actions, dtype=np.float64, order="C")}
        self._pool._send([values[key] for key in self._action_keys])
        state = self._pool._recv()
        terminated = state[self._done] & ~state[self._trunc]
        return state[self._obs], state[self._reward], terminated, state[self._env_id]


def _row_order(info: dict, count: int, rows: np.ndarray | None = None) -> np.ndarray | None:
    """Where each of `rows` (default: all) is in EnvPool's outputs, which it labels with env
    ids; None when they already come in that order."""
    ids = np.asarray(info["env_id"])
    wanted = np.arange(count) if rows is None else np.asarray(rows)
    if np.array_equal(ids, wanted):
        return None
    position = {int(env): index for index, env in enumerate(ids)}
    return np.array([position[int(row)] for row in wanted])

"""Tabular Q-learning with the paper's two switches, vectorised over seeds with numpy.

One `VectorQLearning` trains one Q table per seed, each with `n_envs` episodes running side by
side, by sampling the environment's exact model. Every seed draws its random numbers from its
own generator in a fixed pattern, so a seed gives the same numbers alone or among others.

- `time_aware`: the table is indexed by the remaining time, Q[tau, s, a] (equation 3).
- `peb`: bootstrap at time-limit truncations, never at terminations (equation 6).
The target itself is `tl_core.time_limits.td_target`, the one place that rule lives.

Updates are online, or from an experience replay buffer (uniform sampling, a minibatch per
step, as in Zhang & Sutton 2017). Several updates of one table entry inside a batch are
merged into one move towards their mean target, with the step size compounded as if they had
been applied one after the other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tl_core import exact
from tl_core.agents.tabular_sampling import ModelSampler, table_row, table_times
from tl_core.envs.tabular import TabularModel
from tl_core.time_limits import SwitchedConfig, td_target

RANDOM_CHUNK = 512
# Bounds that keep a mistyped setting from eating the machine's memory (a classroom server
# gets values typed by anyone); each is far above what the paper's experiments use.
MAX_TIME_LIMIT = 100_000
MAX_ENVS = 100_000
MAX_REPLAY = 100_000_000
MAX_TABLE_ENTRIES = 200_000_000


@dataclass(frozen=True)
class QLearningConfig(SwitchedConfig):
    time_limit: int
    gamma: float
    time_aware: bool = False
    peb: bool = False
    behaviour: str = "random"  # "random" or "epsilon-greedy"
    epsilon: float = 0.1
    step_size: float = 0.1
    step_size_decay: float = 0.0  # alpha_n = step_size * n ** -decay, n = updates of the entry
    q_init: float = 0.0
    n_envs: int = 1
    replay_capacity: int = 0  # 0: learn online from each transition
    replay_batch: int = 10

    def __post_init__(self) -> None:
        if self.time_limit < 1:
            raise ValueError(f"time_limit must be at least 1, got {self.time_limit}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if self.behaviour not in ("random", "epsilon-greedy"):
            raise ValueError(
                f"behaviour must be 'random' or 'epsilon-greedy', not {self.behaviour!r}"
            )
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {self.epsilon}")
        if not 0.0 < self.step_size <= 1.0:
            raise ValueError(f"step_size must be in (0, 1], got {self.step_size}")
        if not 0.0 <= self.step_size_decay <= 1.0:
            raise ValueError(f"step_size_decay must be in [0, 1], got {self.step_size_decay}")
        if self.n_envs < 1:
            raise ValueError(f"n_envs must be at least 1, got {self.n_envs}")
        if self.replay_capacity < 0 or self.replay_batch < 1:
            raise ValueError("replay_capacity must be >= 0 and replay_batch >= 1")
        for name, value, most in (
            ("time_limit", self.time_limit, MAX_TIME_LIMIT),
            ("n_envs", self.n_envs, MAX_ENVS),
            ("replay_capacity", self.replay_capacity, MAX_REPLAY),
            ("replay_batch", self.replay_batch, MAX_ENVS),
        ):
            if value > most:
                raise ValueError(f"{name} must be at most {most:,}, got {value:,}")


def check_table_size(model: TabularModel, config: QLearningConfig, n_seeds: int) -> None:
    """Refuse tables that would not fit in memory, with the reason."""
    times = table_times(config.time_limit, config.time_aware)
    entries = n_seeds * (times * model.n_states * model.n_actions + config.replay_capacity)
    if entries > MAX_TABLE_ENTRIES:
        raise ValueError(
            f"the tables would hold {entries:,} entries (seeds x remaining times x states x "
            f"actions, and replay); at most {MAX_TABLE_ENTRIES:,}"
        )


class VectorQLearning:
    """Q-learning on a `TabularModel` for several seeds at once."""

    def __init__(self, model: TabularModel, config: QLearningConfig, seeds: Sequence[int]):
        if len(seeds) == 0:
            raise ValueError("at least one seed is needed")
        self.model = model
        self.config = config
        self.seeds = tuple(int(s) for s in seeds)
        n_seeds, n_envs = len(self.seeds), config.n_envs
        self.n_times = table_times(config.time_limit, config.time_aware)
        shape = (n_seeds, self.n_times, model.n_states, model.n_actions)
        check_table_size(model, config, n_seeds)
        self.q = np.full(shape, config.q_init, dtype=np.float64)
        if config.time_aware:
            self.q[:, 0] = 0.0  # v(s, 0) = 0 by equation 3: no time left, no return
        self.counts = np.zeros(shape, dtype=np.int64)
        # max_a Q per (seed, time, state) row, kept in step with q: gathering it is far
        # cheaper than a max over the action axis of every sampled row
        self._greedy_value = self.q.reshape(-1, model.n_actions).max(-1)
        self._rngs = [np.random.default_rng(seed) for seed in self.seeds]
        self._seed_rows = np.arange(n_seeds)[:, None]
        # uniforms per episode and step: action, transition, reset (+ explore, tie-breaks)
        self._per_step = 3 if config.behaviour == "random" else 4 + model.n_actions
        replaying = config.replay_capacity > 0
        self._draws = n_envs * self._per_step + (config.replay_batch if replaying else 0)
        self._uniforms = np.empty((n_seeds, RANDOM_CHUNK, self._draws))
        self._cursor = RANDOM_CHUNK
        self._sampler = ModelSampler(model)
        self.steps = 0
        self.updates = 0
        self._returns_sum = np.zeros(n_seeds)  # of the episodes finished since the last take
        self._returns_count = np.zeros(n_seeds, dtype=np.int64)
        self._running_return = np.zeros((n_seeds, n_envs))  # undiscounted, the paper's score
        self.elapsed = np.zeros((n_seeds, n_envs), dtype=np.int64)
        self.state = self._sampler.start(self._next_uniforms()[..., 2])
        if replaying:
            capacity = config.replay_capacity
            self._buffer = {
                "time": np.zeros((n_seeds, capacity), dtype=np.int64),
                "state": np.zeros((n_seeds, capacity), dtype=np.int64),
                "action": np.zeros((n_seeds, capacity), dtype=np.int64),
                "reward": np.zeros((n_seeds, capacity)),
                "next_state": np.zeros((n_seeds, capacity), dtype=np.int64),
                "terminated": np.zeros((n_seeds, capacity), dtype=bool),
                "truncated": np.zeros((n_seeds, capacity), dtype=bool),
            }
            self._buffer_size = 0
            self._buffer_position = 0

    # -- random numbers: one generator per seed, consumed in a fixed pattern -------------------

    def _next_uniforms(self) -> np.ndarray:
        if self._cursor >= RANDOM_CHUNK:
            for rng, block in zip(self._rngs, self._uniforms, strict=True):
                rng.random(out=block)
            self._cursor = 0
        u = self._uniforms[:, self._cursor]
        self._cursor += 1
        n_envs = self.config.n_envs
        return u[:, : n_envs * self._per_step].reshape(len(self.seeds), n_envs, self._per_step)

    def _replay_uniforms(self) -> np.ndarray:
        return self._uniforms[:, self._cursor - 1, self.config.n_envs * self._per_step :]

    # -- the agent ----------------------------------------------------------------------------

    def time_index(self, elapsed: np.ndarray) -> np.ndarray:
        """The table row: the remaining time T - t for a TA agent, always 0 otherwise."""
        return table_row(elapsed, self.config.time_limit, self.config.time_aware)

    def _act(self, u: np.ndarray, time: np.ndarray) -> np.ndarray:
        n_actions = self.model.n_actions
        random_action = np.minimum((u[..., 0] * n_actions).astype(np.int64), n_actions - 1)
        if self.config.behaviour == "random":
            return random_action
        table = self.q.reshape(-1, n_actions)
        rows = self._rows(self._seed_rows, time, self.state)
        ties = table[rows] == self._greedy_value[rows][..., None]
        greedy = np.argmax(ties * u[..., 4 : 4 + n_actions], axis=-1)  # uniform among ties
        return np.where(u[..., 3] < self.config.epsilon, random_action, greedy)

    def _rows(self, seed_rows, time, state):
        """Flat row numbers into the table viewed as [seeds * times * states, actions]."""
        return (seed_rows * self.n_times + time) * self.model.n_states + state

    def _learn(self, seed_rows, time, state, action, reward, next_state, terminated, truncated):
        n_actions = self.model.n_actions
        table = self.q.reshape(-1, n_actions)
        next_time = np.maximum(time - 1, 0) if self.config.time_aware else time
        next_value = self._greedy_value[self._rows(seed_rows, next_time, next_state)]
        target = td_target(
            reward, next_value, terminated, truncated, self.config.gamma, self.config.peb
        )
        flat = (self._rows(seed_rows, time, state) * n_actions + action).ravel()
        q = self.q.reshape(-1)
        error = target.ravel() - q[flat]
        small_table = q.size <= 4 * flat.size
        if small_table:  # count over all of it, no sort
            repeats = np.bincount(flat, minlength=q.size)
            entries = np.flatnonzero(repeats)
            repeats = repeats[entries]
            summed = np.bincount(flat, weights=error, minlength=q.size)[entries]
        else:
            entries, inverse, repeats = np.unique(flat, return_inverse=True, return_counts=True)
            summed = np.bincount(inverse, weights=error)
        counts = self.counts.reshape(-1)
        counts[entries] += repeats
        alpha = self.config.step_size
        if self.config.step_size_decay:
            alpha = alpha * counts[entries] ** -self.config.step_size_decay
        compounded = 1.0 - (1.0 - alpha) ** repeats
        q[entries] += compounded * (summed / repeats)
        if small_table:
            self._greedy_value = table.max(-1)
        else:
            touched = entries // n_actions
            self._greedy_value[touched] = table[touched].max(-1)
        self.updates += flat.size

    def step(self) -> None:
        """One step of every episode of every seed, and the updates it brings."""
        u = self._next_uniforms()
        time = self.time_index(self.elapsed)
        action = self._act(u, time)
        next_state = self._sampler.transition(self.state, action, u[..., 1])
        reward = self.model.rewards[self.state, action, next_state]
        terminated = self.model.terminal[next_state]
        self.elapsed += 1
        truncated = (self.elapsed >= self.config.time_limit) & ~terminated
        self._running_return += reward

        if self.config.replay_capacity > 0:
            self._store(time, action, reward, next_state, terminated, truncated)
            self._learn_from_replay()
        else:
            rows = np.broadcast_to(self._seed_rows, self.state.shape)
            self._learn(rows, time, self.state, action, reward, next_state, terminated, truncated)

        done = terminated | truncated
        self.state = next_state
        if done.any():
            self.state[done] = self._sampler.start(u[..., 2][done])
            self.elapsed[done] = 0
            self._returns_sum += np.where(done, self._running_return, 0.0).sum(-1)
            self._returns_count += done.sum(-1)
            self._running_return[done] = 0.0
        self.steps += 1

    def _store(self, time, action, reward, next_state, terminated, truncated) -> None:
        capacity = self.config.replay_capacity
        for env in range(self.config.n_envs):
            position = self._buffer_position
            buffer = self._buffer
            buffer["time"][:, position] = time[:, env]
            buffer["state"][:, position] = self.state[:, env]
            buffer["action"][:, position] = action[:, env]
            buffer["reward"][:, position] = reward[:, env]
            buffer["next_state"][:, position] = next_state[:, env]
            buffer["terminated"][:, position] = terminated[:, env]
            buffer["truncated"][:, position] = truncated[:, env]
            self._buffer_position = (position + 1) % capacity
            self._buffer_size = min(self._buffer_size + 1, capacity)

    def _learn_from_replay(self) -> None:
        u = self._replay_uniforms()
        picks = np.minimum((u * self._buffer_size).astype(np.int64), self._buffer_size - 1)
        rows = np.broadcast_to(self._seed_rows, picks.shape)
        sample = {key: values[rows, picks] for key, values in self._buffer.items()}
        self._learn(
            rows,
            sample["time"],
            sample["state"],
            sample["action"],
            sample["reward"],
            sample["next_state"],
            sample["terminated"],
            sample["truncated"],
        )

    def run(self, steps: int) -> None:
        for _ in range(steps):
            self.step()

    # -- what the learned tables say --------------------------------------------------------------

    def take_mean_episode_return(self) -> np.ndarray:
        """Mean return of the training episodes finished since the last call, per seed (nan if
        none finished)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = self._returns_sum / self._returns_count
        self._returns_sum[:] = 0.0
        self._returns_count[:] = 0
        return mean

    def greedy_policy(self) -> np.ndarray:
        """One-hot greedy policy per seed: [seeds, tau, S, A] (TA) or [seeds, S, A]."""
        q = self.q if self.config.time_aware else self.q[:, 0]
        return exact.greedy(q)

    def evaluate(self) -> np.ndarray:
        """The exact return of the policy each seed learned: its greedy one."""
        return self.evaluate_greedy()

    def evaluate_greedy(self, time_limit: int | None = None, gamma: float | None = None):
        """Exact expected return of each seed's greedy policy from the start distribution."""
        time_limit = time_limit or self.config.time_limit
        gamma = self.config.gamma if gamma is None else gamma
        policy = self.greedy_policy()
        if self.config.time_aware and time_limit != self.config.time_limit:
            raise ValueError("a time-aware table is evaluated under the limit it learned")
        values = exact.evaluate_policy(
            self.model, policy, time_limit, gamma, time_aware=self.config.time_aware
        )
        return exact.start_value(self.model, values[:, time_limit])

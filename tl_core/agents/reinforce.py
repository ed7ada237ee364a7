"""Tabular REINFORCE (Monte Carlo policy gradient) with a softmax policy, vectorised over seeds.

The policy is pi(a | row, s) = softmax(theta[row, s, :]), where the row is the remaining time
for a time-aware learner and a single row otherwise (`tl_core.agents.tabular_sampling`, the
same indexing as the tabular Q-learner): a time-unaware learner can only randomise, and its
best policy is the best stochastic stationary one (`tl_core.exact.best_stationary_policy`).

One update is one batch of `n_envs` complete episodes per seed, all started together and
played to their end (a termination or the time limit T). It ascends the time-limited objective
of equation 2, J = E[sum_t gamma^t r_t], by its likelihood-ratio gradient

    grad J = E[ sum_t gamma^t (G_t - b(row_t, s_t)) grad log pi(a_t | row_t, s_t) ],
    G_t = sum_{k >= t} gamma^(k - t) r_k  (up to the episode's end, nothing after: eq. 2),

with grad_theta[row, s, :] log pi(a | row, s) = onehot(a) - pi(. | row, s) for the softmax.
The baseline b is a running mean of the returns seen from each row and state in earlier
batches, so it never depends on the actions it weighs and leaves the gradient unbiased. A
Monte Carlo return has no value to bootstrap from at a timeout, so there is no PEB here.

The config's `step_size` is the learning rate alpha_k = step_size * k ** -step_size_decay
at the k-th update, `q_init` the initial preferences. Every seed draws its uniforms from its
own generator in a fixed pattern, so a seed gives the same numbers alone or among others.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from tl_core import exact
from tl_core.agents.tabular_sampling import ModelSampler, table_row, table_times
from tl_core.envs.tabular import TabularModel

BASELINE_STEP = 0.1  # how fast the baseline follows the returns; any value in (0, 1] is unbiased


class ReinforceConfig(Protocol):
    time_limit: int
    gamma: float
    time_aware: bool
    peb: bool
    step_size: float
    step_size_decay: float
    q_init: float
    n_envs: int
    replay_capacity: int


def softmax(preferences: np.ndarray) -> np.ndarray:
    """pi(a | .) over the last axis, computed stably."""
    shifted = preferences - preferences.max(-1, keepdims=True)
    weights = np.exp(shifted)
    return weights / weights.sum(-1, keepdims=True)


def returns_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = r_t + gamma G_{t+1} along the first (time) axis, G = 0 after the last step (eq. 2:
    the return stops at the time limit; rewards after a termination are zero)."""
    returns = np.zeros_like(rewards)
    following = np.zeros_like(rewards[0])
    for t in range(len(rewards) - 1, -1, -1):
        following = rewards[t] + gamma * following
        returns[t] = following
    return returns


class VectorReinforce:
    """REINFORCE on a `TabularModel` for several seeds at once; the interface of
    `tl_core.agents.qlearning.VectorQLearning` that `tl_core.train_tabular` drives."""

    def __init__(self, model: TabularModel, config: ReinforceConfig, seeds: Sequence[int]):
        if len(seeds) == 0:
            raise ValueError("at least one seed is needed")
        if config.peb:
            raise ValueError("REINFORCE has no value estimate to bootstrap from: PEB is off")
        if config.replay_capacity:
            raise ValueError("REINFORCE learns from its own episodes: replay_capacity must be 0")
        self.model = model
        self.config = config
        self.seeds = tuple(int(s) for s in seeds)
        self.n_times = table_times(config.time_limit, config.time_aware)
        shape = (len(self.seeds), self.n_times, model.n_states, model.n_actions)
        self.preferences = np.full(shape, config.q_init, dtype=np.float64)
        self.baseline = np.zeros(shape[:-1])
        self._sampler = ModelSampler(model)
        self._rngs = [np.random.default_rng(seed) for seed in self.seeds]
        self.steps = 0  # updates, each from a batch of n_envs episodes per seed
        self.updates = 0  # (state, action) gradient terms summed, over all seeds
        self._returns_sum = np.zeros(len(self.seeds))
        self._returns_count = np.zeros(len(self.seeds), dtype=np.int64)

    @property
    def q(self) -> np.ndarray:
        """The learner's table, where the run worker and the views look for it:
        the preferences theta[seed, row, s, a]."""
        return self.preferences

    def _uniforms(self) -> np.ndarray:
        """[seeds, T, n_envs, 3]: action, transition, and (at t = 0) start, per seed's generator."""
        shape = (self.config.time_limit, self.config.n_envs, 3)
        return np.stack([rng.random(shape) for rng in self._rngs])

    def _play_batch(self):
        """One batch of episodes, each array [T, seeds, envs]: rows, states, actions,
        policies, rewards, and whether the episode was still going."""
        config, model = self.config, self.model
        u = self._uniforms()
        n_seeds, n_envs, limit = len(self.seeds), config.n_envs, config.time_limit
        seed_rows = np.broadcast_to(np.arange(n_seeds)[:, None], (n_seeds, n_envs))
        state = self._sampler.start(u[:, 0, :, 2])
        alive = np.ones((n_seeds, n_envs), dtype=bool)
        played = {key: [] for key in ("row", "state", "action", "policy", "reward", "alive")}
        for t in range(limit):
            row = np.broadcast_to(table_row(t, limit, config.time_aware), state.shape)
            policy = softmax(self.preferences[seed_rows, row, state])
            chosen = (np.cumsum(policy, -1) <= u[:, t, :, 0, None]).sum(-1)
            action = np.minimum(chosen, model.n_actions - 1)
            next_state = self._sampler.transition(state, action, u[:, t, :, 1])
            reward = np.where(alive, model.rewards[state, action, next_state], 0.0)
            for key, value in zip(
                played, (row, state, action, policy, reward, alive.copy()), strict=True
            ):
                played[key].append(value)
            alive &= ~model.terminal[next_state]
            state = next_state
            if not alive.any():
                break
        return {key: np.stack(values) for key, values in played.items()}

    def step(self) -> None:
        """One policy-gradient update per seed from a fresh batch of episodes."""
        config = self.config
        batch = self._play_batch()
        returns = returns_to_go(batch["reward"], config.gamma)
        steps_taken = len(returns)
        discount = config.gamma ** np.arange(steps_taken)[:, None, None]
        seed_rows = np.broadcast_to(np.arange(len(self.seeds))[None, :, None], returns.shape)
        where = (seed_rows, batch["row"], batch["state"])
        visited = batch["alive"]
        advantage = returns - self.baseline[where]
        weight = np.where(visited, discount * advantage, 0.0)
        score = np.eye(self.model.n_actions)[batch["action"]] - batch["policy"]
        gradient = np.zeros_like(self.preferences)
        np.add.at(gradient, where, weight[..., None] * score)
        self.steps += 1
        alpha = config.step_size * self.steps**-config.step_size_decay
        self.preferences += alpha * gradient / config.n_envs
        self._follow_returns(where, returns, visited)
        self.updates += int(visited.sum())
        episode_returns = batch["reward"].sum(0)  # undiscounted, the paper's score
        self._returns_sum += episode_returns.sum(-1)
        self._returns_count += episode_returns.shape[-1]

    def _follow_returns(self, where, returns: np.ndarray, visited: np.ndarray) -> None:
        """Move the baseline of each visited (row, state) towards its batch's mean return."""
        totals = np.zeros_like(self.baseline)
        counts = np.zeros_like(self.baseline)
        np.add.at(totals, where, np.where(visited, returns, 0.0))
        np.add.at(counts, where, visited.astype(float))
        seen = counts > 0
        means = totals[seen] / counts[seen]
        self.baseline[seen] += BASELINE_STEP * (means - self.baseline[seen])

    def run(self, steps: int) -> None:
        for _ in range(steps):
            self.step()

    # -- what the learned policies say ------------------------------------------------------------

    def policy(self) -> np.ndarray:
        """Action probabilities per seed: [seeds, tau, S, A] (TA) or [seeds, S, A]."""
        probabilities = softmax(self.preferences)
        return probabilities if self.config.time_aware else probabilities[:, 0]

    def take_mean_episode_return(self) -> np.ndarray:
        """Mean return of the training episodes played since the last call, per seed."""
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = self._returns_sum / self._returns_count
        self._returns_sum[:] = 0.0
        self._returns_count[:] = 0
        return mean

    def evaluate(self) -> np.ndarray:
        """The exact expected return of each seed's stochastic policy from the start
        distribution (equation 2)."""
        values = exact.evaluate_policy(
            self.model,
            self.policy(),
            self.config.time_limit,
            self.config.gamma,
            time_aware=self.config.time_aware,
        )
        return exact.start_value(self.model, values[:, self.config.time_limit])

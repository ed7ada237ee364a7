"""Running observation normalisation for PPO.

Each observation dimension is shifted and scaled by the running mean and variance of every
observation seen in training so far (updated once per vector step, with the parallel-variance
formula, for every member of a seed group at once), then clipped to [-10, 10], as OpenAI
Baselines' `VecNormalize` does for the paper's MuJoCo runs (its reward scaling is an option of
PPO, `normalize_rewards`, which uses `GroupNormalizer` for the discounted return). The
remaining-time feature of a time-aware agent is left as it is: it already lies in [-1, 1] and
its distribution shifts as episodes lengthen.
"""

from __future__ import annotations

import numpy as np

CLIP = 10.0
EPSILON = 1e-8


def normalise(obs, mean, var, skip_last: bool) -> np.ndarray:
    """(obs - mean) / sqrt(var), clipped to [-CLIP, CLIP]; the time feature left as it is."""
    normalised = np.clip((obs - mean) / np.sqrt(var + EPSILON), -CLIP, CLIP)
    if skip_last:
        normalised[..., -1] = np.asarray(obs)[..., -1]
    return normalised.astype(np.float32)


class RunningNormalizer:
    """One policy's statistics: acting and evaluating with a fixed normaliser."""

    def __init__(self, size: int, skip_last: bool = False, enabled: bool = True) -> None:
        self.size = size
        self.skip_last = skip_last
        self.enabled = enabled
        self.mean = np.zeros(size)
        self.var = np.ones(size)
        self.count = EPSILON

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if not self.enabled:
            return np.asarray(obs, dtype=np.float32)
        return normalise(obs, self.mean, self.var, self.skip_last)

    def frozen_copy(self) -> RunningNormalizer:
        """A copy that keeps today's statistics (for acting while training goes on)."""
        copy = RunningNormalizer(self.size, self.skip_last, self.enabled)
        copy.load(self.state())
        return copy

    def state(self) -> dict[str, np.ndarray]:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": np.array(self.count)}

    def load(self, state: dict[str, np.ndarray]) -> None:
        self.mean = np.asarray(state["mean"], dtype=np.float64).copy()
        self.var = np.asarray(state["var"], dtype=np.float64).copy()
        self.count = float(np.asarray(state["count"]))


class GroupNormalizer:
    """The running statistics of every member of a seed group, updated together: each member
    from its own environments' observations, (members, envs, obs)."""

    def __init__(self, members: int, size: int, skip_last: bool, enabled: bool) -> None:
        self.size = size
        self.skip_last = skip_last
        self.enabled = enabled
        self.mean = np.zeros((members, size))
        self.var = np.ones((members, size))
        self.count = np.full(members, EPSILON)

    def update(self, batch: np.ndarray) -> None:
        """The parallel-variance update with a batch of (members, n, obs)."""
        batch = np.asarray(batch, dtype=np.float64)
        n = batch.shape[1]
        if n == 1:  # one env per member: the same numbers without the reductions
            batch_mean, batch_var = batch[:, 0], 0.0
        else:
            batch_mean, batch_var = batch.mean(1), batch.var(1)
        count = self.count[:, None]
        delta = batch_mean - self.mean
        total = count + n
        self.mean = self.mean + delta * n / total
        self.var = (self.var * count + batch_var * n + delta**2 * count * n / total) / total
        self.count = total[:, 0]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Normalise (members, n, obs) with each member's statistics."""
        if not self.enabled:
            return np.asarray(obs, dtype=np.float32)
        return normalise(obs, self.mean[:, None], self.var[:, None], self.skip_last)

    def member(self, m: int) -> RunningNormalizer:
        """Member m's statistics as they are now (a copy)."""
        single = RunningNormalizer(self.size, self.skip_last, self.enabled)
        single.load(self.member_state(m))
        return single

    def member_state(self, m: int) -> dict[str, np.ndarray]:
        return {
            "mean": self.mean[m].copy(),
            "var": self.var[m].copy(),
            "count": np.array(self.count[m]),
        }

    def load_member(self, m: int, state: dict[str, np.ndarray]) -> None:
        self.mean[m] = np.asarray(state["mean"], dtype=np.float64)
        self.var[m] = np.asarray(state["var"], dtype=np.float64)
        self.count[m] = float(np.asarray(state["count"]))

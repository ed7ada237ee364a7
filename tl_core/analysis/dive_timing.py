"""When should a time-aware hopper dive? What the objective gains from diving at T rather
than where the learned agent dives (section 2.4, Fig. 5).

A TA hopper that falls at step k < T ends with a dive: its last `DIVE_STEPS` rewards. The
counterfactual keeps the same dive but moves it to the limit: the hopping before it goes on
until T - DIVE_STEPS at its own mean reward (the mean over the steady part of the episode),
then the same dive rewards. Both reward sequences are scored by the time-limited return
(equation 2), at the run's γ and undiscounted. The gain, relative to the agent's own return,
says how strongly each objective asks for the photo finish: with γ=0.99 the steps near T
weigh γ^k ≈ 0.07, so a late dive adds little; with γ=1 every step counts alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

DIVE_STEPS = 10  # the last steps of a falling episode, counted as its dive
STEADY_FROM = 50  # the first steps (the start) do not count towards the hopping reward


def time_limited_return(rewards: Sequence[float] | np.ndarray, gamma: float) -> float:
    """sum_t gamma^t r_t over an episode's rewards (equation 2)."""
    rewards = np.asarray(rewards, dtype=float)
    return float(np.sum(rewards * gamma ** np.arange(len(rewards))))


def dive_at_the_limit(rewards: Sequence[float] | np.ndarray, time_limit: int) -> np.ndarray:
    """The episode's rewards with its dive moved to the limit: the hopping before the dive
    continued at its mean reward until T - DIVE_STEPS, then the dive."""
    rewards = np.asarray(rewards, dtype=float)
    if len(rewards) >= time_limit or len(rewards) <= STEADY_FROM + DIVE_STEPS:
        raise ValueError(
            f"an episode of {len(rewards)} steps (T={time_limit}) has no early dive to move"
        )
    before, dive = rewards[:-DIVE_STEPS], rewards[-DIVE_STEPS:]
    hopping = before[STEADY_FROM:].mean()
    extra = np.full(time_limit - len(rewards), hopping)
    return np.concatenate([before, extra, dive])


def episode_rewards(policy: Any, env: Any, seed: int) -> tuple[np.ndarray, bool]:
    """One episode's rewards under the policy's mean action, and whether it terminated."""
    from tl_core.evaluation import play_episode

    episode = play_episode(policy.act, env, 1.0, seed, keep_rewards=True)
    return np.array(episode["rewards"]), episode["terminated"]


def dive_gains(
    policy: Any, config: dict[str, Any], episodes: int, seed: int
) -> list[dict[str, float]]:
    """For each evaluation episode that ends by a fall before T: its end step, and the gain of
    diving at T instead, relative to its own return, at the run's γ and at γ=1."""
    from tl_core.envs.factory import make_env
    from tl_core.evaluation import EVAL_SEED_OFFSET

    limit, gamma = int(config["time_limit"]), float(config["gamma"])
    env = make_env(config["env_id"], limit, bool(config["time_aware"]), config.get("env_kwargs"))
    gains = []
    try:
        for index in range(episodes):
            rewards, terminated = episode_rewards(policy, env, seed + EVAL_SEED_OFFSET + index)
            early = terminated and STEADY_FROM + DIVE_STEPS < len(rewards) < limit
            if not early:  # it reached the limit (falling on its last step, or not at all)
                continue
            moved = dive_at_the_limit(rewards, limit)
            gains.append(
                {
                    "end_step": float(len(rewards)),
                    "gain": _relative(moved, rewards, gamma),
                    "undiscounted_gain": _relative(moved, rewards, 1.0),
                }
            )
    finally:
        env.close()
    return gains


def _relative(moved: np.ndarray, rewards: np.ndarray, gamma: float) -> float:
    own = time_limited_return(rewards, gamma)
    return (time_limited_return(moved, gamma) - own) / abs(own)

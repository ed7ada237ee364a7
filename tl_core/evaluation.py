"""Evaluate a policy: deterministic actions, fresh episodes, the paper's measures.

Actions are the policy's mean (or most likely choice); with `sampled=True` they are drawn from
its distribution instead, with a generator seeded from the episode's seed (`action_rng`), so a
sampled evaluation is as repeatable as a deterministic one.

Per episode: the return (sum of rewards; for the cube pusher, the targets reached), the
discounted return (gamma^t weighting, the measure of Fig. 6 for Hopper and Walker), the
length, and for MuJoCo tasks the final pose (`qpos` at the last step: Fig. 5's photo finish).
The loop calls the numpy policy and the environment only, so a 10^6-step episode runs at
nearly the environment's own rate.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from tl_core.agents.policy import NumpyActorCritic
from tl_core.envs.factory import make_env

EVAL_SEED_OFFSET = 1_000_000  # evaluation episodes never reuse a training episode's seed
# the sampled actions' stream is spawned from the episode's seed, apart from the stream that
# Gymnasium seeds with the same number for the environment's own randomness
ACTION_STREAM = 1


def action_rng(seed: int) -> np.random.Generator:
    """The generator of an episode's sampled actions."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(ACTION_STREAM,)))


def play_episode(
    act: Callable[[np.ndarray], np.ndarray],
    env,
    gamma: float,
    seed: int,
    keep_rewards: bool = False,
) -> dict[str, Any]:
    """One episode from `env.reset(seed=seed)` until it terminates or its time limit cuts it:
    the return, the discounted return, the length, whether it terminated, and with
    `keep_rewards` every reward in order."""
    obs, _ = env.reset(seed=seed)
    total = discounted = 0.0
    discount = 1.0
    length = 0
    terminated = truncated = False
    rewards: list[float] = []
    step = env.step
    while not (terminated or truncated):
        obs, reward, terminated, truncated, _ = step(act(obs))
        total += reward
        discounted += discount * reward
        discount *= gamma
        length += 1
        if keep_rewards:
            rewards.append(float(reward))
    episode = {
        "return": float(total),
        "discounted_return": float(discounted),
        "length": length,
        "terminated": bool(terminated),
    }
    if keep_rewards:
        episode["rewards"] = rewards
    return episode


def run_episode(
    policy: NumpyActorCritic, env, gamma: float, seed: int, sampled: bool = False
) -> dict[str, Any]:
    """An evaluation episode (`play_episode` with the policy's evaluation or sampled actions),
    with the cube pusher's targets and a MuJoCo task's final pose."""
    act = functools.partial(policy.sample, rng=action_rng(seed)) if sampled else policy.act
    episode = play_episode(act, env, gamma, seed)
    if hasattr(env.unwrapped, "targets_reached"):
        episode["targets"] = int(env.unwrapped.targets_reached)
    data = getattr(env.unwrapped, "data", None)
    if data is not None and hasattr(data, "qpos"):
        episode["final_qpos"] = [float(x) for x in data.qpos]
    return episode


def evaluate(
    policy: NumpyActorCritic,
    env_id: str,
    time_limit: int,
    time_aware: bool,
    episodes: int,
    seed: int,
    gamma: float,
    env_kwargs: Mapping[str, Any] | None = None,
    sampled: bool = False,
) -> dict[str, Any]:
    """Mean measures over `episodes` episodes, and each episode's (`"episodes"`)."""
    env = make_env(env_id, time_limit, time_aware, env_kwargs)
    try:
        first = seed + EVAL_SEED_OFFSET
        runs = [run_episode(policy, env, gamma, first + i, sampled) for i in range(episodes)]
    finally:
        env.close()
    returns = np.array([r["return"] for r in runs])
    summary: dict[str, Any] = {
        "return": float(returns.mean()),
        "return_std": float(returns.std()),
        "discounted_return": float(np.mean([r["discounted_return"] for r in runs])),
        "length": float(np.mean([r["length"] for r in runs])),
        "terminated_fraction": float(np.mean([r["terminated"] for r in runs])),
        "episodes": runs,
        "time_limit": time_limit,
    }
    if runs and "targets" in runs[0]:
        summary["targets"] = float(np.mean([r["targets"] for r in runs]))
    if runs and "final_qpos" in runs[0]:
        summary["final_qpos"] = np.mean([r["final_qpos"] for r in runs], axis=0).tolist()
        summary["final_x"] = summary["final_qpos"][0]
    return summary

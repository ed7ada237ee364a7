"""Fig. 6's survival (section 3.2): how long a policy keeps going past its training limit.

PEB agents trained on partial episodes of T steps are evaluated in episodes of up to 10^6 steps
("to prevent infinitely long evaluation episodes"), scored by the discounted return with the
run's gamma. Per episode: the steps until termination or the cap (`survival`), whether it
reached the cap, and the discounted and undiscounted returns; per seed, the median survival.

Such an episode may run 10^6 steps, so the loop here is the evaluation loop of
`tl_core.evaluation.run_episode` with `fast_mean_action`, the policy's mean action computed
into buffers allocated once (the same numbers as `NumpyActorCritic.act`; a test checks it).
The environment's own step is most of the time that is left.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tl_core.agents.normalization import CLIP, EPSILON
from tl_core.agents.policy import NumpyActorCritic
from tl_core.analysis.verdicts import Comparison, compare
from tl_core.envs.factory import make_env
from tl_core.evaluation import EVAL_SEED_OFFSET, play_episode

DEFAULT_CAP = 10**6
DEFAULT_EPISODES = 5


class TimeAwareSurvivalError(ValueError):
    """Survival up to a cap is measured for time-unaware policies only."""


def fast_mean_action(policy: NumpyActorCritic) -> Callable[[np.ndarray], np.ndarray]:
    """`policy.act` for a Box action, with no array allocated per call: the returned action is
    one buffer, overwritten by the next call."""
    if policy.action.discrete:
        raise ValueError("fast_mean_action is for Box actions")
    normalizer = policy.normalizer
    enabled, skip_last = normalizer.enabled, normalizer.skip_last
    mean, scale = normalizer.mean.copy(), np.sqrt(normalizer.var + EPSILON)
    centred = np.empty(normalizer.size)
    normalised = np.empty(normalizer.size, dtype=np.float32)
    layers = [(w, b, np.empty(b.shape)) for w, b in policy.policy_weights]
    hidden, (out_weight, out_bias, out) = layers[:-1], layers[-1]
    low, high = np.asarray(policy.action.low), np.asarray(policy.action.high)
    action = np.empty(policy.action.size, dtype=np.float32)
    subtract, divide, maximum, minimum = np.subtract, np.divide, np.maximum, np.minimum
    matmul, add, tanh, copyto = np.matmul, np.add, np.tanh, np.copyto

    def act(obs: np.ndarray) -> np.ndarray:
        if enabled:
            divide(subtract(obs, mean, out=centred), scale, out=centred)
            minimum(maximum(centred, -CLIP, out=centred), CLIP, out=centred)
            if skip_last:
                centred[-1] = obs[-1]
            copyto(normalised, centred, casting="same_kind")
        else:
            copyto(normalised, obs, casting="same_kind")
        h = normalised
        for weight, bias, buffer in hidden:
            h = tanh(add(matmul(h, weight, out=buffer), bias, out=buffer), out=buffer)
        add(matmul(h, out_weight, out=out), out_bias, out=out)
        copyto(action, minimum(maximum(out, low, out=out), high, out=out), casting="same_kind")
        return action

    return act


def sampled_action(policy: NumpyActorCritic, seed: int) -> Callable[[np.ndarray], np.ndarray]:
    """`policy.sample` with its own generator: the mean plus the learned standard deviation
    times Gaussian noise, clipped to the bounds, as the training rollouts act. The draws
    depend on `seed` alone (the episode's), not on the environment's random stream."""
    rng = np.random.default_rng([seed, 1])

    def act(obs: np.ndarray) -> np.ndarray:
        return policy.sample(obs, rng)

    return act


def survive(
    act: Callable[[np.ndarray], np.ndarray], env, gamma: float, seed: int
) -> dict[str, Any]:
    """One episode in `env` (whose time limit is the cap): steps until termination or the cap,
    and the returns."""
    episode = play_episode(act, env, gamma, seed)
    return {
        "survival": episode["length"],
        "terminated": episode["terminated"],
        "discounted_return": episode["discounted_return"],
        "return": episode["return"],
    }


def survival_record(
    policy: NumpyActorCritic,
    env_id: str,
    gamma: float,
    *,
    cap: int = DEFAULT_CAP,
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    time_aware: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
    sampled: bool = False,
) -> dict[str, Any]:
    """One seed's survival over `episodes` episodes capped at `cap` steps (the seeds of
    `tl_core.evaluation.evaluate`: `seed` + EVAL_SEED_OFFSET + i). The median survival is
    numpy's (the mean of the two middle episodes for an even count). `sampled`: actions drawn
    from the policy's Gaussian as in training (`sampled_action`), not its mean."""
    if time_aware:
        raise TimeAwareSurvivalError(
            "a time-aware policy reads the remaining time of its training limit; capped at "
            f"{cap} steps it would read times it never saw, so its survival is not measured "
            "(the PEB and standard agents of Fig. 6 are time-unaware)"
        )
    env = make_env(env_id, cap, False, env_kwargs)
    try:
        inputs, observed = policy.policy_weights[0][0].shape[0], env.observation_space.shape[0]
        if inputs != observed:
            raise ValueError(
                f"the policy reads {inputs} inputs, {env_id} gives {observed} (a time-aware "
                "policy has one more)"
            )
        first = seed + EVAL_SEED_OFFSET
        runs = [
            survive(
                sampled_action(policy, first + i) if sampled else fast_mean_action(policy),
                env,
                gamma,
                first + i,
            )
            for i in range(episodes)
        ]
    finally:
        env.close()
    for run in runs:
        run["reached_cap"] = run["survival"] >= cap
    survival = [run["survival"] for run in runs]
    discounted = [run["discounted_return"] for run in runs]
    return {
        "env_id": env_id,
        "cap": int(cap),
        "actions": "sampled" if sampled else "mean",
        "gamma": float(gamma),
        "eval_seed": int(seed),
        "episodes": runs,
        "survival": survival,
        "median_survival": float(np.median(survival)),
        "reached_cap_fraction": float(np.mean([run["reached_cap"] for run in runs])),
        "discounted_returns": discounted,
        "mean_discounted_return": float(np.mean(discounted)),
    }


def survival_of_checkpoint(
    path: str | Path,
    *,
    cap: int = DEFAULT_CAP,
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
) -> dict[str, Any]:
    """`survival_record` of a checkpoint's policy with its run's env and gamma, plus its agent,
    training seed and training time limit."""
    from tl_core.checkpoints import load_checkpoint

    checkpoint = load_checkpoint(path)
    config = checkpoint["config"]
    record = survival_record(
        checkpoint["policy"],
        config["env_id"],
        float(config["gamma"]),
        cap=cap,
        episodes=episodes,
        seed=seed,
        time_aware=bool(config["time_aware"]),
        env_kwargs=config.get("env_kwargs") or None,
    )
    return {
        "agent": checkpoint["agent"],
        "seed": int(checkpoint["seed"]),
        "time_limit": int(config["time_limit"]),
        **record,
    }


def survival_verdict(
    peb: Sequence[Mapping[str, Any]], standard: Sequence[Mapping[str, Any]]
) -> Comparison:
    """The verdict on "PEB survives longer than standard": the seeds' median survivals
    compared (`tl_core.analysis.verdicts.compare`)."""
    return compare([r["median_survival"] for r in peb], [r["median_survival"] for r in standard])

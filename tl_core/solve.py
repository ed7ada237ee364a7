"""Exact answers for a tabular environment, in the result shape of `tl train`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from tl_core import describe, exact
from tl_core.analysis.last_moment import greedy_p_jump, p_jump_by_remaining
from tl_core.envs.factory import tabular_model
from tl_core.envs.tabular import TabularEnv
from tl_core.presets import PresetError

OBJECTIVES = ("time-limited", "time-unlimited", "time-unaware")


def env_defaults(env_id: str) -> tuple[int, float]:
    """The environment's default time limit and discount."""
    spec = gym.spec(env_id)
    base = gym.make(env_id).unwrapped
    assert isinstance(base, TabularEnv)
    return int(spec.max_episode_steps or base.default_time_limit), base.default_gamma


def solve(
    env_id: str,
    time_limit: int | None = None,
    gamma: float | None = None,
    objective: str = "time-limited",
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    if objective not in OBJECTIVES:
        raise PresetError(f"unknown objective {objective!r}; use one of {', '.join(OBJECTIVES)}")
    model = tabular_model(env_id, env_kwargs)
    default_limit, default_gamma = env_defaults(env_id)
    time_limit = default_limit if time_limit is None else time_limit
    gamma = default_gamma if gamma is None else gamma
    if time_limit < 1:
        raise PresetError(f"T must be at least 1, got {time_limit}")
    if not 0.0 <= gamma <= 1.0:
        raise PresetError(f"gamma must be in [0, 1], got {gamma}")

    is_last_moment = env_id == "tl/LastMoment-v0"
    metrics: dict[str, float] = {}
    p_jump: Any = None
    if objective == "time-limited":
        q = exact.backward_induction(model, time_limit, gamma)
        time_aware = True
        metrics["return"] = float(exact.start_value(model, q[time_limit].max(-1)))
        p_jump = greedy_p_jump(q, True)
    elif objective == "time-unlimited":
        try:
            q = exact.value_iteration(model, gamma)
        except exact.NotConverged as error:
            raise PresetError(str(error)) from None
        time_aware = False
        metrics["return"] = float(exact.start_value(model, q.max(-1)))
        policy = exact.greedy(q)
        limited = exact.evaluate_policy(model, policy, time_limit, gamma, time_aware=False)
        limited = limited[time_limit]
        metrics["time_limited_return"] = float(exact.start_value(model, limited))
        p_jump = greedy_p_jump(q, False)
    else:
        behaviour = exact.uniform_policy(model)
        q = exact.time_unaware_fixed_point(model, behaviour, time_limit, gamma)
        time_aware = False
        policy = exact.greedy(q)
        limited = exact.evaluate_policy(model, policy, time_limit, gamma, time_aware=False)
        limited = limited[time_limit]
        metrics["return"] = float(exact.start_value(model, limited))
        if is_last_moment:
            optimum = exact.last_moment_time_unaware_optimum(model, time_limit, gamma)
            p_jump = optimum.p_jump
            metrics["return"] = optimum.value

    result: dict[str, Any] = {
        "env": env_id,
        "objective": objective,
        "config": {
            "env_id": env_id,
            "time_limit": time_limit,
            "gamma": gamma,
            "objective": objective,
            "env_kwargs": dict(env_kwargs or {}),
            **({"behaviour": "random"} if objective == "time-unaware" else {}),
        },
        "metrics": metrics,
    }
    result.update(describe.describe_tables(model, q, time_aware))
    if is_last_moment:
        result["p_jump_by_remaining"] = p_jump_by_remaining(time_limit, p_jump)
    return result

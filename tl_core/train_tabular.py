"""Train a tabular experiment for a list of seeds and report it in the shared result shape."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from tl_core import describe, exact
from tl_core.agents.qlearning import VectorQLearning
from tl_core.agents.reinforce import VectorReinforce, softmax
from tl_core.analysis.last_moment import greedy_p_jump, p_jump_by_remaining
from tl_core.analysis.seeds import mean_and_stderr
from tl_core.envs.factory import tabular_model
from tl_core.envs.last_moment import JUMP, STATE_A
from tl_core.envs.tabular import TabularModel
from tl_core.presets import TabularExperiment

CURVE_POINTS = 20

TabularLearner = VectorQLearning | VectorReinforce
Progress = Callable[[TabularLearner, dict[str, Any]], None]


def make_learner(
    model: TabularModel, config: TabularExperiment, seeds: Sequence[int]
) -> TabularLearner:
    """The learner the config names: Q-learning or REINFORCE."""
    if config.algorithm == "reinforce":
        return VectorReinforce(model, config, seeds)
    return VectorQLearning(model, config, seeds)


def train_tabular_seeds(
    config: TabularExperiment,
    seeds: Sequence[int],
    on_progress: Progress | None = None,
) -> list[dict[str, Any]]:
    """Train every seed of `config` (its switches set, `Switches.apply`) at once. One result
    per seed: its final table `q` (Q[tau, s, a] for a time-aware agent, Q[s, a] otherwise;
    REINFORCE's softmax preferences in the same shapes), `metrics` and `curve` (a list of
    points; `return` is the exact return of the policy learned so far: greedy for Q-learning,
    the stochastic one for REINFORCE). `on_progress(learner, point)` runs after each curve
    point; `point` has the seeds' values."""
    model = tabular_model(config.env_id, dict(config.env_kwargs))
    learner = make_learner(model, config, seeds)
    every = config.eval_every or max(1, config.steps // CURVE_POINTS)
    curves: list[list[dict[str, Any]]] = [[] for _ in seeds]
    started = time.perf_counter()
    done = 0
    while done < config.steps:
        chunk = min(every, config.steps - done)
        learner.run(chunk)
        done += chunk
        returns = learner.evaluate()
        training = learner.take_mean_episode_return()
        for i, curve in enumerate(curves):
            training_return = float(training[i]) if np.isfinite(training[i]) else None
            curve.append(
                {"step": done, "return": float(returns[i]), "training_return": training_return}
            )
        if on_progress is not None:
            on_progress(
                learner,
                {"step": done, "total_steps": config.steps, "points": [c[-1] for c in curves]},
            )
    seconds = time.perf_counter() - started
    tables = learner.q if config.time_aware else learner.q[:, 0]
    returns = learner.evaluate()
    per_seed_updates = learner.updates // len(learner.seeds)
    return [
        {
            "seed": seed,
            "q": tables[i].copy(),
            "metrics": {
                "return": float(returns[i]),
                "steps": learner.steps,
                "updates": per_seed_updates,
                "seconds": round(seconds, 4),
            },
            "curve": curves[i],
        }
        for i, seed in enumerate(learner.seeds)
    ]


def train_tabular(
    config: TabularExperiment,
    seeds: Sequence[int],
    on_progress: Progress | None = None,
) -> dict[str, Any]:
    """Train every seed at once and report them together (the shape `tl train` prints)."""
    started = time.perf_counter()
    runs = train_tabular_seeds(config, seeds, on_progress)
    result = combine_tabular(config, runs)
    seconds = time.perf_counter() - started
    result["metrics"]["seconds"] = round(seconds, 4)
    updates = sum(run["metrics"]["updates"] for run in runs)
    result["metrics"]["updates"] = updates
    result["metrics"]["updates_per_second"] = round(updates / seconds) if seconds > 0 else None
    return result


def combine_tabular(config: TabularExperiment, runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Several seeds' results in one: tables and greedy values averaged over seeds, the
    learning curve as mean and standard error; `tl solve`'s keys for the tables. REINFORCE's
    tables are its action probabilities, its values those of its stochastic policy."""
    model = tabular_model(config.env_id, dict(config.env_kwargs))
    tables = np.stack([np.asarray(run["q"]) for run in runs])
    returns = [run["metrics"]["return"] for run in runs]
    curve: dict[str, list] = {"step": [], "return": [], "stderr": [], "training_return": []}
    for points in zip(*(run["curve"] for run in runs), strict=True):
        mean, stderr = mean_and_stderr([p["return"] for p in points])
        training = [p["training_return"] for p in points if p["training_return"] is not None]
        curve["step"].append(points[0]["step"])
        curve["return"].append(mean)
        curve["stderr"].append(stderr)
        curve["training_return"].append(mean_and_stderr(training)[0] if training else None)
    mean_return, stderr_return = mean_and_stderr(returns)
    result: dict[str, Any] = {
        "env": config.env_id,
        "agent": config.switches.name,
        **({"algorithm": config.algorithm} if config.algorithm != "qlearning" else {}),
        "seeds": [run["seed"] for run in runs],
        "config": dataclasses.asdict(config),
        "metrics": {
            "return": mean_return,
            "return_stderr": stderr_return,
            "return_by_seed": returns,
            "steps": runs[0]["metrics"]["steps"],
        },
        "curve": curve,
    }
    if config.algorithm == "reinforce":
        result.update(describe_policies(model, config, softmax(tables)))
        return result
    result.update(
        describe.describe_tables(model, tables.mean(0), config.time_aware, tables.max(-1).mean(0))
    )
    if config.env_id == "tl/LastMoment-v0":
        p = np.mean([greedy_p_jump(table, config.time_aware) for table in tables], 0)
        result["p_jump_by_remaining"] = p_jump_by_remaining(config.time_limit, p)
    return result


def describe_policies(
    model: TabularModel, config: TabularExperiment, policies: np.ndarray
) -> dict[str, Any]:
    """`tl solve`'s keys for stochastic policies [seeds, (tau,) s, a]: the seed-averaged
    action probabilities as the table, the exact values of each seed's policy, averaged."""
    values = exact.evaluate_policy(
        model, policies, config.time_limit, config.gamma, time_aware=config.time_aware
    )
    values = values.mean(0) if config.time_aware else values[:, config.time_limit].mean(0)
    out = describe.describe_tables(model, policies.mean(0), config.time_aware, values)
    if config.env_id == "tl/LastMoment-v0":
        p_jump = policies.mean(0)[..., STATE_A, JUMP]
        out["p_jump_by_remaining"] = p_jump_by_remaining(
            config.time_limit, p_jump[1:] if config.time_aware else p_jump
        )
    return out

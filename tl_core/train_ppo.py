"""Train PPO runs of one configuration as a seed group: per member, its learning curve,
evaluations, checkpoints and final metrics.

`train_ppo_group` trains the members together (`tl_core.agents.ppo.PPO`); each member's
numbers are what it would get alone. A member can be stopped on its own (`members_to_stop`,
polled after every update): it is then no longer evaluated, saved or reported, while the
others go on. Its share of the batch keeps being computed until the group ends, since taking
it out would change nothing but the speed. A member whose parameters stop being finite fails
on its own the same way (`on_member_failed(m, error)`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tl_core.agents.ppo_config import CURVE_KEYS
from tl_core.checkpoints import save_checkpoint
from tl_core.evaluation import evaluate
from tl_core.presets import PPOExperiment

# on_progress(ppo, member, point) after each curve point of a member
Progress = Callable[[Any, int, dict[str, Any]], None]


@dataclasses.dataclass
class Member:
    """One run of a group: its seed, where its final checkpoint goes, and how to resume it."""

    seed: int
    checkpoint_path: str | Path | None = None
    resume_state: dict[str, Any] | None = None
    curve: dict[str, list] | None = None  # the curve so far, when resuming


def train_ppo_group(
    experiment: PPOExperiment,
    members: Sequence[Member],
    on_progress: Progress | None = None,
    on_update: Callable[[Any], None] | None = None,
    members_to_stop: Callable[[], set[int]] | None = None,
    on_member_failed: Callable[[int, str], None] | None = None,
) -> list[dict[str, Any] | None]:
    """Train every member of `experiment` (its switches set, `Switches.apply`) to its steps;
    one result per member (None for a member that was stopped or failed). `on_update(ppo)`
    runs after every update and may raise to stop the whole group."""
    import torch

    from tl_core.agents.ppo import PPO

    torch.set_num_threads(1)  # several workers share few cores: one thread each is fastest
    states = [m.resume_state for m in members]
    ppo = PPO(experiment, [m.seed for m in members], states if any(states) else None)
    curves = [m.curve if m.curve is not None else {key: [] for key in CURVE_KEYS} for m in members]
    active = set(range(len(members)))
    started = time.perf_counter()
    next_point = (ppo.steps // experiment.eval_every + 1) * experiment.eval_every
    try:
        while ppo.steps < experiment.steps and active:
            stats = ppo.train_iteration(experiment.steps)
            if on_update is not None:
                on_update(ppo)
            if members_to_stop is not None:
                active -= members_to_stop()
            for m in sorted(ppo.diverged_members() & active):
                active.discard(m)
                if on_member_failed is not None:
                    on_member_failed(m, f"diverged at step {ppo.steps}: non-finite parameters")
            if ppo.steps >= next_point or ppo.steps >= experiment.steps:
                next_point += experiment.eval_every
                actor = ppo.actor()
                for m in sorted(active):
                    point = curve_point(
                        ppo, m, actor.member(m), experiment, members[m].seed, stats[m]
                    )
                    point["seconds"] = round(time.perf_counter() - started, 3)
                    for key in CURVE_KEYS:
                        curves[m][key].append(point[key])
                    if on_progress is not None:
                        on_progress(ppo, m, point)
        seconds = time.perf_counter() - started
        actor = ppo.actor()
        return [
            _final(ppo, m, actor.member(m), experiment, members[m], curves[m], seconds)
            if m in active
            else None
            for m in range(len(members))
        ]
    finally:
        ppo.close()


def train_ppo(
    experiment: PPOExperiment,
    seed: int,
    checkpoint_path: str | Path | None = None,
) -> dict[str, Any]:
    """One run: a group of one."""
    (result,) = train_ppo_group(experiment, [Member(seed, checkpoint_path)])
    return result


def _final(ppo, m, policy, experiment, member: Member, curve, seconds) -> dict:
    final = evaluate(
        policy,
        experiment.env_id,
        experiment.final_eval_limit,
        experiment.time_aware,
        experiment.eval_episodes,
        member.seed,
        experiment.gamma,
        experiment.env_kwargs,
    )
    metrics = final_metrics(final, experiment, ppo, seconds)
    resolved = dataclasses.asdict(ppo.config)
    result: dict[str, Any] = {
        "env": experiment.env_id,
        "agent": experiment.switches.name,
        "seed": member.seed,
        "config": resolved,
        "metrics": metrics,
        "curve": curve,
        "policy": policy,  # a NumpyActorCritic: for Python callers, not for JSON
    }
    if member.checkpoint_path is not None:
        path = save_checkpoint(
            member.checkpoint_path,
            config=resolved,
            agent=experiment.switches.name,
            seed=member.seed,
            policy=policy,
            training_state=ppo.member_state(m),
            metrics=metrics,
        )
        result["checkpoint"] = str(path)
    return result


def curve_point(ppo, m: int, policy, experiment: PPOExperiment, seed: int, stats) -> dict:
    evaluation = evaluate(
        policy,
        experiment.env_id,
        experiment.curve_eval_limit,
        experiment.time_aware,
        experiment.curve_eval_episodes,
        seed,
        experiment.gamma,
        experiment.env_kwargs,
    )
    recent = [r for r, _ in ppo.finished_episodes[m][-20:]]
    return {
        "step": ppo.steps,
        "return": evaluation.get(experiment.metric, evaluation["return"]),
        "discounted_return": evaluation["discounted_return"],
        "length": evaluation["length"],
        "training_return": float(np.mean(recent)) if recent else None,
        "seconds": None,
        "stats": stats,
        "evaluation": evaluation,
    }


def final_metrics(final: dict, experiment: PPOExperiment, ppo, seconds: float) -> dict[str, Any]:
    metrics = {
        "return": final["return"],
        "return_std": final["return_std"],
        "discounted_return": final["discounted_return"],
        "length": final["length"],
        "terminated_fraction": final["terminated_fraction"],
        "eval_time_limit": final["time_limit"],
        "eval_episodes": len(final["episodes"]),
        "steps": ppo.steps,
        "updates": ppo.updates,
        "seconds": round(seconds, 3),
        "steps_per_second": round(ppo.steps / seconds, 1) if seconds > 0 else None,
        "metric": experiment.metric,
        "group_size": ppo.members,  # the seeds trained together (steps_per_second is per run)
    }
    for key in ("targets", "final_qpos", "final_x"):
        if key in final:
            metrics[key] = final[key]
    metrics["score"] = final.get(experiment.metric, final["return"])
    return metrics

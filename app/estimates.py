"""How long training would take on this machine, from the speed of the runs it stored.

A PPO run's metrics keep its wall seconds, its steps per second and the size of the seed
group it trained in (`tl_core.agents.ppo`). The estimate for runs to be trained takes the
median speed of stored runs of the same environment (of any PPO run when there are none),
from groups of the nearest size, and lets the server's workers train the groups side by side.
Where it has to guess (another environment, a larger group) it guesses slow: see
`per_run_rate`.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from tl_core.presets import step_cost
from tl_core.runs import RunSpec


@dataclass(frozen=True)
class Estimate:
    seconds: float
    basis: str  # what the speed was measured on

    @property
    def minutes(self) -> int:
        return max(1, math.ceil(self.seconds / 60))

    def button(self) -> str:
        return f"Train (≈ {self.minutes} min on this machine)"


@dataclass(frozen=True)
class MeasuredSpeed:
    env_id: str
    group_size: int
    steps_per_second: float  # per run, while its group trained


def measured_speeds(rows: Sequence[dict[str, Any]]) -> list[MeasuredSpeed]:
    speeds = []
    for row in rows:
        metrics = row.get("metrics") or {}
        seconds, steps = metrics.get("seconds"), metrics.get("steps") or row.get("step")
        if row["kind"] != "ppo" or row["status"] != "done" or not seconds or not steps:
            continue
        group = int(metrics.get("group_size") or 1)
        speeds.append(MeasuredSpeed(row["config"].get("env_id", ""), group, steps / seconds))
    return speeds


def training_estimate(
    rows: Sequence[dict[str, Any]], groups: Sequence[Sequence[RunSpec]], workers: int
) -> Estimate | None:
    """The wall time to train `groups` (the runs of each variant, trained as one seed group)
    with `workers` processes, at the speed stored `rows` were trained at; None without any
    PPO run stored to measure."""
    groups = [group for group in groups if group]
    speeds = measured_speeds(rows)
    if not groups or not speeds:
        return None
    env_id = groups[0][0].config.get("env_id", "")
    same_env = [s for s in speeds if s.env_id == env_id]
    pool = same_env or speeds
    size = max(len(group) for group in groups)
    nearest = min(abs(s.group_size - size) for s in pool)
    sample = [s for s in pool if abs(s.group_size - size) == nearest]
    rate = statistics.median(per_run_rate(s, env_id, size) for s in sample)
    group_seconds = max(max(int(spec.config["steps"]) for spec in group) / rate for group in groups)
    rounds = math.ceil(len(groups) / max(1, workers))
    where = f"{env_id} runs" if same_env else f"PPO runs (none of {env_id} is stored)"
    scaled = []
    if any(step_cost(s.env_id) != step_cost(env_id) for s in sample):
        costly = sorted(e for e in {s.env_id for s in sample} | {env_id} if step_cost(e) != 1)
        scaled += [f"a step of {e} taken as {step_cost(e):g} Hopper steps" for e in costly]
    if sample[0].group_size < size:
        scaled.append(f"a group of {size} taken to share its worker's steps/s")
    basis = (
        f"{len(sample)} stored {where} trained here at a median "
        f"{statistics.median(s.steps_per_second for s in sample):,.0f} steps/s per run in "
        f"groups of {sample[0].group_size}"
        + (f" ({'; '.join(scaled)}: {rate:,.0f} steps/s per run)" if scaled else "")
        + f"; {len(groups)} group(s) on {workers} worker(s)"
    )
    return Estimate(rounds * group_seconds, basis)


def per_run_rate(speed: MeasuredSpeed, env_id: str, group_size: int) -> float:
    """The steps/s per run `speed` foretells for a run of `env_id` in a group of `group_size`.
    Erring slow: a larger group is taken to share the worker's steps/s among its runs (a
    group runs a little faster than that), a smaller one to run no faster per run than the
    measured group (it runs faster); a step of another environment costs as `step_cost` says."""
    rate = speed.steps_per_second * min(1.0, speed.group_size / group_size)
    return rate * step_cost(speed.env_id) / step_cost(env_id)

"""How long training would take on this machine, from the speed of the runs it stored.

A PPO run's metrics keep its wall seconds, its steps per second and the size of the seed
group it trained in (`tl_core.agents.ppo`). The estimate for runs to be trained takes the
median speed of stored runs of the same environment (of any PPO run when there are none),
from groups of the nearest size, and lets the server's workers train the groups side by side.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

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
    rate = statistics.median(s.steps_per_second for s in sample)
    group_seconds = max(max(int(spec.config["steps"]) for spec in group) / rate for group in groups)
    rounds = math.ceil(len(groups) / max(1, workers))
    where = f"{env_id} runs" if same_env else f"PPO runs (none of {env_id} is stored)"
    basis = (
        f"{len(sample)} stored {where} trained here at a median {rate:,.0f} steps/s per run "
        f"in groups of {sample[0].group_size}; {len(groups)} group(s) on {workers} worker(s)"
    )
    return Estimate(rounds * group_seconds, basis)

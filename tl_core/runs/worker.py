"""What a worker does with a task: train it, and report as it goes.

A task is a plain dict (it crosses process and machine boundaries): its kind, its resolved
config, and its runs (run id, seed and, for PPO, the run's checkpoint directory). A tabular
task trains all its seeds at once, vectorised, and reports each seed as its own run; a PPO
task trains its runs as one seed group (`tl_core.train_ppo.train_ppo_group`), each reported as
its own run. Reports are plain dicts passed to `emit`:

    started, progress (step, total_steps), curve (a learning-curve point), snapshot (arrays
    for the views), checkpoint (a file to resume from), done (final metrics), failed (error),
    cancelled

`should_stop()` is polled between updates; when it says so, the task's open runs end with
`cancelled`. `runs_to_stop()` (PPO only) names the runs to stop on their own: those end with
`cancelled` and the others go on. The same function runs in a local worker process and in a
Ray task.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

Emit = Callable[[dict[str, Any]], None]
RunsToStop = Callable[[], set[str]]
FINAL = ("done", "failed", "cancelled")


class Cancelled(Exception):
    pass


def experiment_from_config(kind: str, config: dict[str, Any]):
    from tl_core.presets import PPOExperiment, TabularExperiment

    values = dict(config)
    if kind == "tabular":
        return TabularExperiment(**values)
    values["hidden_sizes"] = tuple(values["hidden_sizes"])
    return PPOExperiment(**values)


def execute_task(
    task: dict[str, Any],
    emit: Emit,
    should_stop: Callable[[], bool],
    runs_to_stop: RunsToStop | None = None,
) -> None:
    runs = task["runs"]
    ended: set[str] = set()

    def report(message: dict[str, Any]) -> None:
        if message["type"] in FINAL:
            ended.add(message["run_id"])
        emit(message)

    def open_runs() -> list[str]:
        return [run["run_id"] for run in runs if run["run_id"] not in ended]

    try:
        for run in runs:
            report({"type": "started", "run_id": run["run_id"], "pid": os.getpid()})
        if task["kind"] == "tabular":
            _tabular(task, report, should_stop)
        else:
            _ppo(task, report, should_stop, runs_to_stop or set)
    except Cancelled:
        for run_id in open_runs():
            report({"type": "cancelled", "run_id": run_id})
    except Exception as error:  # the runs fail; the worker lives on for the next task
        text = f"{type(error).__name__}: {error}"
        detail = traceback.format_exc(limit=6)
        for run_id in open_runs():
            report({"type": "failed", "run_id": run_id, "error": text, "detail": detail})


def _tabular(task: dict[str, Any], emit: Emit, should_stop: Callable[[], bool]) -> None:
    from tl_core.train_tabular import train_tabular_seeds

    config = experiment_from_config("tabular", task["config"])
    runs = task["runs"]
    seeds = [run["seed"] for run in runs]

    def on_progress(learner, point):
        if should_stop():
            raise Cancelled
        tables = learner.q if config.time_aware else learner.q[:, 0]
        for i, run in enumerate(runs):
            step = point["step"]
            emit(
                {
                    "type": "curve",
                    "run_id": run["run_id"],
                    "step": step,
                    "point": point["points"][i],
                }
            )
            emit(
                {
                    "type": "snapshot",
                    "run_id": run["run_id"],
                    "step": step,
                    "arrays": {"q": tables[i].copy()},
                }
            )
            emit(
                {
                    "type": "progress",
                    "run_id": run["run_id"],
                    "step": step,
                    "total_steps": point["total_steps"],
                }
            )

    results = train_tabular_seeds(config, seeds, on_progress)
    for run, result in zip(runs, results, strict=True):
        step = result["metrics"]["steps"]
        emit(
            {
                "type": "snapshot",
                "run_id": run["run_id"],
                "step": step,
                "arrays": {"q": result["q"]},
            }
        )
        emit({"type": "done", "run_id": run["run_id"], "step": step, "metrics": result["metrics"]})


def _ppo(
    task: dict[str, Any], emit: Emit, should_stop: Callable[[], bool], runs_to_stop: RunsToStop
) -> None:
    from tl_core.checkpoints import save_checkpoint
    from tl_core.train_ppo import train_ppo_group

    config = experiment_from_config("ppo", task["config"])
    runs = task["runs"]
    stopped: set[int] = set()

    def on_progress(ppo, m: int, point: dict[str, Any]) -> None:
        run = runs[m]
        policy = ppo.policy(m)
        _emit_point(emit, run["run_id"], point)
        step = point["step"]
        emit({"type": "snapshot", "run_id": run["run_id"], "step": step, "arrays": policy.arrays()})
        path = save_checkpoint(
            Path(run["checkpoint_dir"]) / f"step{step}.pt",
            config=task["config"],
            agent=config.switches.name,
            seed=run["seed"],
            policy=policy,
            training_state=ppo.member_state(m),
            metrics={},
        )
        emit({"type": "checkpoint", "run_id": run["run_id"], "step": step, "path": str(path)})

    def on_update(ppo) -> None:
        if should_stop():
            raise Cancelled
        for m, run in enumerate(runs):
            if m not in stopped:
                emit(
                    {
                        "type": "progress",
                        "run_id": run["run_id"],
                        "step": ppo.steps,
                        "total_steps": config.steps,
                    }
                )

    def members_to_stop() -> set[int]:
        asked = runs_to_stop()
        newly = {m for m, run in enumerate(runs) if run["run_id"] in asked} - stopped
        for m in sorted(newly):
            emit({"type": "cancelled", "run_id": runs[m]["run_id"]})
        stopped.update(newly)
        return newly

    def on_member_failed(m: int, error: str) -> None:
        stopped.add(m)
        emit({"type": "failed", "run_id": runs[m]["run_id"], "error": error})

    members = [_member(run) for run in runs]
    results = train_ppo_group(
        config, members, on_progress, on_update, members_to_stop, on_member_failed
    )
    for run, result in zip(runs, results, strict=True):
        if result is not None:  # None: stopped on its own, and already reported cancelled
            _emit_result(emit, run["run_id"], result)


def _member(run: dict[str, Any]):
    """A run as a member of the group; a resumed run goes on from its checkpoint and curve."""
    from tl_core.agents.ppo_config import CURVE_KEYS
    from tl_core.checkpoints import load_checkpoint
    from tl_core.train_ppo import Member

    final_path = Path(run["checkpoint_dir"]) / "final.pt"
    resume = run.get("resume")
    if not resume:
        return Member(run["seed"], final_path)
    checkpoint = load_checkpoint(resume["checkpoint"])
    curve = {key: [p.get(key) for p in resume["curve"]] for key in CURVE_KEYS}
    return Member(run["seed"], final_path, checkpoint["training_state"], curve)


def _emit_point(emit: Emit, run_id: str, point: dict[str, Any]) -> None:
    from tl_core.agents.ppo_config import CURVE_KEYS

    emit(
        {
            "type": "curve",
            "run_id": run_id,
            "step": point["step"],
            "point": {key: point[key] for key in CURVE_KEYS},
        }
    )


def _emit_result(emit: Emit, run_id: str, result: dict[str, Any]) -> None:
    metrics = result["metrics"]
    step = metrics["steps"]
    emit({"type": "snapshot", "run_id": run_id, "step": step, "arrays": result["policy"].arrays()})
    emit({"type": "checkpoint", "run_id": run_id, "step": step, "path": result["checkpoint"]})
    emit({"type": "done", "run_id": run_id, "step": step, "metrics": _plain(metrics)})


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value

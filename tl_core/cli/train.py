"""`tl train`, `tl sweep` and `tl eval`: training goes through the run manager and its store,
so a run that is already stored (or training elsewhere) is reused instead of retrained."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

import numpy as np

from tl_core.cli.common import (
    RunFailed,
    UsageError,
    group_size_of,
    open_manager,
    parse_agent,
    task_count,
)
from tl_core.cli.format import format_eval, format_ppo, format_result, format_sweep
from tl_core.presets import Preset, PresetError, get_preset, resolve
from tl_core.time_limits import Switches


def train_preset(args: argparse.Namespace) -> Preset:
    from tl_core.presets import ppo_experiment_for_env

    if args.env_id is not None:
        if args.preset is not None:
            raise UsageError("give a preset or --env, not both")
        experiment = ppo_experiment_for_env(args.env_id, args.time_limit)
        return Preset(args.env_id, f"PPO on {args.env_id}", experiment)
    if args.preset is None:
        raise UsageError("give a preset (tl presets lists them) or --env ENV_ID")
    return get_preset(args.preset)


def assignments_of(args: argparse.Namespace) -> list[str]:
    assignments = list(args.set)
    for key in ("time_limit", "gamma", "steps"):
        value = getattr(args, key, None)
        if value is not None:
            assignments.append(f"{key}={value}")
    return assignments


MAX_SEEDS = 10_000


def choose_seeds(default: tuple[int, ...], count: int | None, explicit: list[int] | None):
    if count is not None and explicit is not None:
        raise UsageError("give either --seeds or --seed-list, not both")
    if explicit is not None:
        if len(explicit) > MAX_SEEDS:
            raise UsageError(f"at most {MAX_SEEDS:,} seeds, got {len(explicit):,}")
        return explicit
    if count is None:
        return list(default)
    if count < 1:
        raise UsageError(f"--seeds must be at least 1, got {count}")
    if count > MAX_SEEDS:
        raise UsageError(f"--seeds must be at most {MAX_SEEDS:,}, got {count:,}")
    if count <= len(default):
        return list(default[:count])
    step = default[1] - default[0] if len(default) > 1 else 1
    return [default[0] + i * step for i in range(count)]


def check_runnable(preset: Preset, config, seeds: int) -> None:
    """Build what a run needs once here, so a bad setting is a usage error, not a failed run."""
    from tl_core.envs.factory import EnvError, make_env

    if preset.kind != "ppo":
        from tl_core.agents.qlearning import check_table_size
        from tl_core.envs.factory import tabular_model

        model = tabular_model(config.env_id, dict(config.env_kwargs))
        for time_aware in (False, True):
            try:
                check_table_size(model, dataclasses.replace(config, time_aware=time_aware), seeds)
            except ValueError as error:
                raise UsageError(str(error)) from None
        return
    try:
        make_env(config.env_id, config.time_limit, False, config.env_kwargs).close()
    except EnvError as error:
        raise UsageError(str(error)) from None


def run_and_collect(
    manager, preset: Preset, config, agent: Switches, seeds, force: bool, quiet: bool = False
) -> dict[str, Any]:
    """Submit (or reuse) one run per seed, show progress, and report them together."""
    from tl_core.runs import specs_for
    from tl_core.runs.progress import ProgressDisplay

    specs = specs_for(preset.name, preset.kind, config, agent, seeds)
    submissions = manager.submit(specs, force=force)
    run_ids = [s.run_id for s in submissions]
    labels = {
        s.run_id: f"{preset.name} {agent.name} seed {seed}"
        for s, seed in zip(submissions, seeds, strict=True)
    }
    display = None if quiet else ProgressDisplay(manager, labels)
    try:
        statuses = manager.wait(run_ids)
    finally:
        if display is not None:
            display.close()
    failed = {run_id: manager.get(run_id) for run_id, s in statuses.items() if s != "done"}
    if failed:
        details = "; ".join(
            f"run {run_id} {run['status']}: {run['error']}" for run_id, run in failed.items()
        )
        raise RunFailed(details)
    collect = collect_tabular if preset.kind == "tabular" else collect_ppo
    result = collect(manager, preset, config, agent, run_ids)
    result["run_ids"] = run_ids
    result["reused"] = all(s.reused for s in submissions)
    return result


def collect_tabular(manager, preset, config, agent, run_ids) -> dict[str, Any]:
    from tl_core.train_tabular import combine_tabular

    runs = []
    for run_id in run_ids:
        run = manager.get(run_id)
        _, arrays = manager.latest_snapshot(run_id)
        runs.append(
            {
                "seed": run["seed"],
                "q": arrays["q"],
                "metrics": run["metrics"],
                "curve": manager.curve(run_id),
            }
        )
    return {"preset": preset.name, **combine_tabular(agent.apply(config), runs)}


def collect_ppo(manager, preset, config, agent, run_ids) -> dict[str, Any]:
    from tl_core.agents.ppo_config import CURVE_KEYS
    from tl_core.analysis.seeds import mean_and_stderr

    runs = []
    for run_id in run_ids:
        run = manager.get(run_id)
        points = manager.curve(run_id)
        runs.append(
            {
                "run_id": run_id,
                "seed": run["seed"],
                "metrics": run["metrics"],
                "curve": {key: [p.get(key) for p in points] for key in CURVE_KEYS},
                "checkpoint": run["checkpoint"],
            }
        )
    mean, stderr = mean_and_stderr([run["metrics"]["return"] for run in runs])
    metrics = {
        "return": mean,
        "return_stderr": stderr,
        "score": float(np.mean([run["metrics"]["score"] for run in runs])),
        "metric": config.metric,
        "discounted_return": float(np.mean([r["metrics"]["discounted_return"] for r in runs])),
        "length": float(np.mean([run["metrics"]["length"] for run in runs])),
    }
    resolved = dataclasses.asdict(agent.apply(config))
    return {
        "preset": preset.name,
        "env": config.env_id,
        "agent": agent.name,
        "seeds": [run["seed"] for run in runs],
        "config": resolved,
        "metrics": metrics,
        "checkpoints": [run["checkpoint"] for run in runs],
        "runs": runs,
    }


def cmd_train(args: argparse.Namespace, emit) -> int:
    group_size = group_size_of(args)
    preset = train_preset(args)
    agent = parse_agent(args.agent)
    config, sweep = resolve(preset, assignments_of(args))
    seeds = choose_seeds(preset.seeds, args.seeds, args.seed_list)
    check_runnable(preset, config, len(seeds))
    values = [None] if sweep is None else list(sweep[1])
    manager = open_manager(args, task_count(preset, len(values), len(seeds), group_size))
    try:
        if sweep is None:
            result = run_and_collect(manager, preset, config, agent, seeds, args.force)
            text = format_ppo(result) if preset.kind == "ppo" else format_result(result)
            emit(result, text)
            return 0
        key = sweep[0]
        parts = {
            str(value): run_and_collect(
                manager,
                preset,
                dataclasses.replace(config, **{key: value}),
                agent,
                seeds,
                args.force,
            )
            for value in values
        }
    finally:
        manager.close()
    combined = {
        "preset": preset.name,
        "env": config.env_id,
        "agent": agent.name,
        "seeds": seeds,
        "sweep": key,
        "config": {**dataclasses.asdict(config), key: values},
        "metrics": {value: part["metrics"] for value, part in parts.items()},
        "curves": {value: part["curve"] for value, part in parts.items()},
        "run_ids": [run_id for part in parts.values() for run_id in part["run_ids"]],
        "reused": all(part["reused"] for part in parts.values()),
    }
    emit(combined, format_sweep(combined))
    return 0


def cmd_sweep(args: argparse.Namespace, emit) -> int:
    """Every agent x every seed of a preset: one result per run."""
    from tl_core.runs import specs_for
    from tl_core.runs.progress import ProgressDisplay

    group_size = group_size_of(args)
    preset = get_preset(args.preset)
    agents = [parse_agent(name) for name in args.agents.split(",") if name.strip()]
    if not agents:
        raise UsageError("--agents is empty")
    config, sweep = resolve(preset, assignments_of(args))
    seeds = args.seeds if args.seeds is not None else list(preset.seeds)
    check_runnable(preset, config, len(seeds))
    configs = (
        [config]
        if sweep is None
        else [dataclasses.replace(config, **{sweep[0]: v}) for v in sweep[1]]
    )
    specs = [
        spec
        for c in configs
        for agent in agents
        for spec in specs_for(preset.name, preset.kind, c, agent, seeds)
    ]
    manager = open_manager(
        args, task_count(preset, len(configs) * len(agents), len(seeds), group_size)
    )
    try:
        submissions = manager.submit(specs, force=args.force)
        labels = {
            s.run_id: f"{spec.agent} seed {spec.seed}"
            + (f" {sweep[0]}={spec.config[sweep[0]]}" if sweep else "")
            for s, spec in zip(submissions, specs, strict=True)
        }
        display = ProgressDisplay(manager, labels)
        try:
            manager.wait(labels)
        finally:
            display.close()
        results = []
        for submission, spec in zip(submissions, specs, strict=True):
            run = manager.get(submission.run_id)
            item = {
                "run_id": run["id"],
                "preset": preset.name,
                "agent": spec.agent,
                "seed": spec.seed,
                "status": run["status"],
                "reused": submission.reused,
                "metrics": run["metrics"],
                "error": run["error"],
            }
            if sweep:
                item[sweep[0]] = spec.config[sweep[0]]
            results.append(item)
    finally:
        manager.close()
    lines = [
        f"{r['agent']:<8} seed {r['seed']:<6} {r['status']:<9} "
        + (f"return {r['metrics']['return']:.3f}" if r["metrics"] else (r["error"] or ""))
        for r in results
    ]
    emit(results, "\n".join(lines))
    return 0 if all(r["status"] == "done" for r in results) else 1


def cmd_eval(args: argparse.Namespace, emit) -> int:
    from tl_core.checkpoints import CheckpointError, load_checkpoint
    from tl_core.envs.factory import EnvError
    from tl_core.evaluation import evaluate

    if args.episodes < 1:
        raise UsageError(f"--episodes must be at least 1, got {args.episodes}")
    if args.time_limit is not None and args.time_limit < 1:
        raise UsageError(f"T must be at least 1, got {args.time_limit}")
    try:
        checkpoint = load_checkpoint(args.checkpoint)
    except CheckpointError as error:
        raise UsageError(str(error)) from None
    config = checkpoint["config"]
    limit = args.time_limit or config.get("eval_time_limit") or config["time_limit"]
    try:
        result = evaluate(
            checkpoint["policy"],
            config["env_id"],
            limit,
            config["time_aware"],
            args.episodes,
            args.seed,
            config["gamma"],
            config.get("env_kwargs"),
        )
    except EnvError as error:
        raise UsageError(str(error)) from None
    result = {
        "checkpoint": args.checkpoint,
        "env": config["env_id"],
        "agent": checkpoint["agent"],
        "seed": checkpoint["seed"],
        "metrics": result,
    }
    emit(result, format_eval(result))
    return 0


__all__ = ["PresetError", "RunFailed", "UsageError", "cmd_eval", "cmd_sweep", "cmd_train"]

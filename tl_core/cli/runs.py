"""`tl runs list|show|export|delete|cancel|resume`: what the run store holds."""

from __future__ import annotations

import argparse
import csv
import io
import json
from typing import Any

from tl_core.cli.common import RunFailed, UsageError


def _store(args: argparse.Namespace):
    from tl_core.runs import RunStore, StoreError

    try:
        return RunStore(args.store)
    except StoreError as error:
        raise UsageError(str(error)) from None


def _run(store, run_id: str) -> dict[str, Any]:
    run = store.get(run_id)
    if run is None:
        raise UsageError(f"no run {run_id!r} in {store.path}")
    return run


def summary(run: dict[str, Any]) -> dict[str, Any]:
    metrics = run["metrics"] or {}
    return {
        "id": run["id"],
        "preset": run["preset"],
        "kind": run["kind"],
        "agent": run["agent"],
        "seed": run["seed"],
        "status": run["status"],
        "step": run["step"],
        "total_steps": run["total_steps"],
        "return": metrics.get("return"),
        "created": run["created"],
        "finished": run["finished"],
        "error": run["error"],
        "key": run["key"],
    }


def cmd_runs(args: argparse.Namespace, emit) -> int:
    store = _store(args)
    try:
        return ACTIONS[args.action](args, store, emit)
    finally:
        store.close()


def runs_list(args, store, emit) -> int:
    if args.status is not None and args.status not in (
        "queued",
        "running",
        "done",
        "failed",
        "cancelled",
    ):
        raise UsageError(f"unknown status {args.status!r}")
    rows = [summary(run) for run in store.list(preset=args.preset, status=args.status)]
    lines = [f"{'id':<13} {'preset':<28} {'agent':<9} {'seed':>6} {'status':<10} progress"]
    for row in rows:
        total = row["total_steps"] or 0
        ret = "" if row["return"] is None else f" return {row['return']:.3f}"
        lines.append(
            f"{row['id']:<13} {row['preset']:<28} {row['agent']:<9} {row['seed']:>6} "
            f"{row['status']:<10} {row['step']}/{total}{ret}"
        )
    emit(rows, "\n".join(lines) if rows else "no runs")
    return 0


def runs_show(args, store, emit) -> int:
    run = _run(store, args.run_id)
    run["curve_points"] = len(store.curve(run["id"]))
    run["snapshot_steps"] = store.snapshot_steps(run["id"])
    text = "\n".join(
        f"{key}: {json.dumps(value) if isinstance(value, dict) else value}"
        for key, value in run.items()
    )
    emit(run, text)
    return 0


def runs_export(args, store, emit) -> int:
    run = _run(store, args.run_id)
    curve = store.curve(run["id"])
    if args.format == "json":
        text = json.dumps(
            {
                "run": summary(run),
                "config": run["config"],
                "metrics": run["metrics"],
                "curve": curve,
            }
        )
    else:
        columns = sorted(
            {key for point in curve for key in point if not isinstance(point[key], dict | list)}
        )
        columns = ["step"] + [c for c in columns if c != "step"]
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, columns, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        writer.writerows(curve)
        text = buffer.getvalue().rstrip("\n")
    print(text)
    return 0


def runs_delete(args, store, emit) -> int:
    from tl_core.runs.store import ACTIVE, owner_is_alive

    run = _run(store, args.run_id)
    if run["status"] in ACTIVE and owner_is_alive(run["owner"]):
        raise UsageError(f"run {run['id']} is {run['status']}; cancel it first")
    store.delete(run["id"])
    emit({"deleted": run["id"]}, f"deleted {run['id']}")
    return 0


def runs_cancel(args, store, emit) -> int:
    run = _run(store, args.run_id)
    if run["status"] not in ("queued", "running"):
        raise UsageError(f"run {run['id']} is {run['status']}: nothing to cancel")
    store.request_cancel(run["id"])
    emit({"cancel_requested": run["id"]}, f"asked the process training {run['id']} to stop")
    return 0


def runs_resume(args, store, emit) -> int:
    from tl_core.checkpoints import CheckpointError
    from tl_core.cli.common import open_manager
    from tl_core.runs import RunManagerError

    _run(store, args.run_id)
    store.close()
    manager = open_manager(args)
    try:
        try:
            manager.resume(args.run_id)
        except RunManagerError as error:
            raise UsageError(str(error)) from None
        except CheckpointError as error:  # the run's own file is damaged: not a usage error
            raise RunFailed(f"cannot resume run {args.run_id}: {error}") from None
        status = manager.wait([args.run_id])[args.run_id]
        run = manager.get(args.run_id)
    finally:
        manager.close()
    if status != "done":
        raise RunFailed(f"run {args.run_id} {status}: {run['error']}")
    emit(summary(run), f"run {args.run_id} done: return {run['metrics']['return']:.3f}")
    return 0


ACTIONS = {
    "list": runs_list,
    "show": runs_show,
    "export": runs_export,
    "delete": runs_delete,
    "cancel": runs_cancel,
    "resume": runs_resume,
}


def add_runs_parser(commands, parser_class) -> None:
    from tl_core.cli.common import add_executor_options, add_store_options

    runs = commands.add_parser("runs", help="the run store: list, show, export, delete, ...")
    actions = runs.add_subparsers(dest="action", required=True, parser_class=parser_class)
    listing = actions.add_parser("list", help="every stored run")
    listing.add_argument("--preset")
    listing.add_argument("--status")
    for name, help_text in (
        ("show", "one run, whole"),
        ("delete", "remove a run and its files"),
        ("cancel", "stop a queued or running run"),
        ("resume", "go on with a failed PPO run from its checkpoint"),
    ):
        action = actions.add_parser(name, help=help_text)
        action.add_argument("run_id")
    export = actions.add_parser("export", help="a run's learning curve")
    export.add_argument("run_id")
    export.add_argument("--format", choices=("csv", "json"), default="csv")
    for action in actions.choices.values():
        add_store_options(action)
        action.add_argument("--json", action="store_true")
    add_executor_options(actions.choices["resume"], groups=False)  # a resume trains one run

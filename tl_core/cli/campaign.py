"""`tl campaign run|measure|status|list|pack`: the paper's experiments at the paper's scale,
written to static/campaign/ as each variant finishes; `pack` carries the runs of unfinished
variants to another machine or checkout (static/campaign-progress/), and `run` takes them up."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tl_core.cli.common import UsageError, add_executor_options, add_store_options


def add_campaign_parser(commands, parser_class) -> None:
    campaign = commands.add_parser(
        "campaign", help="the paper's experiments with 10 seeds and its budgets, into static/"
    )
    actions = campaign.add_subparsers(dest="action", required=True, parser_class=parser_class)
    run = actions.add_parser("run", help="train what is missing, write each variant when done")
    status = actions.add_parser("status", help="what is done, stale or left, with an estimate")
    listing = actions.add_parser("list", help="the experiments, their variants and budgets")
    measure = actions.add_parser(
        "measure", help="run the claims' evaluations of written variants that lack them"
    )
    pack = actions.add_parser(
        "pack",
        help="copy the unfinished variants' runs (checkpoints, curves) from the store into a "
        "folder to commit or copy; `run` there goes on from them",
    )
    for parser in (run, status, listing, measure, pack):
        parser.add_argument("names", nargs="*", help="only these experiments (default: all)")
        parser.add_argument("--out", help="where results go (default: static/campaign)")
        parser.add_argument("--json", action="store_true")
    for parser in (run, status, pack):
        parser.add_argument(
            "--progress",
            help="the packed runs' folder (default: campaign-progress next to --out)",
        )
    add_store_options(run)
    add_store_options(pack)
    status.add_argument(
        "--store",
        help="also count the steps the unwritten variants' runs have done in this run store "
        "(a running `campaign run`'s)",
    )
    add_executor_options(run)
    status.add_argument("--workers", type=int, help="for the estimate (default: one per core)")
    measure.add_argument(
        "--workers", type=int, help="processes measuring at once (default: one per core)"
    )


def cmd_campaign(args: argparse.Namespace, emit) -> int:
    from tl_core.campaign.progress import ProgressError

    try:
        return _campaign(args, emit)
    except ProgressError as error:
        raise UsageError(str(error)) from None


def _campaign(args: argparse.Namespace, emit) -> int:
    import os

    from tl_core.campaign import progress, runner
    from tl_core.campaign.experiments import BY_NAME, EXPERIMENTS
    from tl_core.shipped import STATIC_DIR

    unknown = [name for name in args.names if name not in BY_NAME]
    if unknown:
        raise UsageError(f"unknown experiment {unknown[0]!r}; known: {', '.join(BY_NAME)}")
    # all: the paper's programme; by name, investigations too
    chosen = [BY_NAME[name] for name in dict.fromkeys(args.names)] if args.names else EXPERIMENTS
    out = Path(args.out) if args.out else STATIC_DIR / "campaign"
    progress_dir = _progress_dir(args, out)
    if args.action == "list":
        rows = [
            {
                "experiment": e.name,
                "figure": e.figure,
                "preset": e.preset,
                "agents": list(e.agents),
                "variants": {v.name: list(v.overrides) for v in e.variants},
                "seeds": list(e.seeds),
                "budget": e.budget,
            }
            for e in chosen
        ]
        text = "\n".join(
            f"{r['experiment']:<32} {r['figure']:<7} {', '.join(r['variants'])}: {r['budget']}"
            for r in rows
        )
        emit(rows, text)
        return 0
    if args.action == "status":
        return _status(args, emit, runner, chosen, out, progress_dir, os.cpu_count() or 1)
    if args.action == "pack":
        return _pack(args, emit, runner, chosen, out, progress_dir)
    if args.action == "measure":
        workers = _workers(args, os.cpu_count() or 1)
        items = [s for s in runner.states(out, chosen) if s.state == "unmeasured"]
        say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.json else print
        written = []
        for item in items:
            say(f"{_name(item)}: measuring ({item.experiment.measure}, {workers} workers)")
            written.append(str(runner.measure_variant(item, out, workers)))
        emit({"written": written}, f"{len(written)} variants measured")
        return 0
    from tl_core.cli.common import open_manager

    manager = open_manager(args, tasks=10_000)
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.json else print
    try:
        if progress_dir.is_dir():
            for line in progress.unpack(manager.store, runner.states(out, chosen), progress_dir):
                say(line)
        written = runner.run(manager, chosen, out, say)
    finally:
        manager.close()
    left = [s for s in runner.states(out, chosen) if s.state != "done"]
    emit(
        {"written": [str(p) for p in written], "left": [_name(s) for s in left]},
        f"{len(written)} variants written; {len(left)} left",
    )
    return 0 if not left else 1


def _progress_dir(args, out: Path) -> Path:
    from tl_core.campaign.progress import default_folder

    if getattr(args, "progress", None):
        return Path(args.progress)
    return default_folder(out)


def _open_store(args):
    """The store `--store` names (it must exist), else the default one."""
    from tl_core.runs.store import RunStore, StoreError

    store_path = Path(args.store) if args.store else None
    if store_path is not None and not store_path.is_file():
        raise UsageError(f"no run store at {store_path}")
    try:
        return RunStore(store_path)
    except StoreError as error:
        raise UsageError(str(error)) from None


def _stored_steps(args, items) -> dict[str, int]:
    """The steps each unwritten variant's runs have done in the store `--store` names, by
    label: what a running `campaign run` has reached. Nothing without `--store`."""
    if not args.store:
        return {}
    store = _open_store(args)
    try:
        steps = {}
        for item in items:
            if item.state in ("missing", "stale"):
                runs = [store.latest(spec.key) for spec in item.specs]
                steps[_name(item)] = sum(int(run["step"]) for run in runs if run is not None)
        return steps
    finally:
        store.close()


def _pack(args, emit, runner, chosen, out: Path, folder: Path) -> int:
    from tl_core.campaign import progress

    store = _open_store(args)
    try:
        packed = progress.pack(store, runner.states(out, chosen), folder)
    finally:
        store.close()
    rows = [
        {"variant": p.label, "runs": p.runs, "finished": p.finished, "steps": p.steps}
        for p in packed
    ]
    lines = [
        f"{r['variant']:<40} {r['runs']:>3} runs ({r['finished']} finished), "
        f"{r['steps']:>13,} steps"
        for r in rows
    ]
    lines.append(f"packed into {folder}" if rows else f"nothing to pack; {folder} is up to date")
    emit({"folder": str(folder), "variants": rows}, "\n".join(lines))
    return 0


def _status(args, emit, runner, chosen, out: Path, folder: Path, cores: int) -> int:
    from tl_core.campaign.experiments import EXPERIMENTS
    from tl_core.campaign.progress import packed

    workers = _workers(args, cores)
    items = runner.states(out, chosen)
    everything = runner.states(out, EXPERIMENTS)  # the rate measured over all that is written
    carried = {label: p.steps for label, p in packed(items, folder).items()}
    stored = _stored_steps(args, items)
    # the store goes on from the packed runs: whichever is further is what is done
    done = {label: max(carried.get(label, 0), stored.get(label, 0)) for label in carried | stored}
    estimate = runner.estimate(items, out, workers, everything, done)
    shared = {_name(s): runner.shares_runs_of(s, everything) for s in items}
    rows = [
        {
            "variant": _name(s),
            "figure": s.experiment.figure,
            "state": s.state,
            "steps": 0 if shared[_name(s)] else s.steps,
            "packed_steps": carried.get(_name(s), 0),
            "stored_steps": stored.get(_name(s), 0),
            "runs_of": shared[_name(s)],
        }
        for s in items
    ]
    lines = [
        f"{r['variant']:<40} {r['figure']:<11} {r['state']:<10} {r['steps']:>13,}"
        + (f"  ({r['packed_steps']:,} packed)" if r["packed_steps"] else "")
        + (f"  ({r['stored_steps']:,} in the store)" if r["stored_steps"] else "")
        + (f"  (measures {r['runs_of']}'s runs)" if r["runs_of"] else "")
        for r in rows
    ]
    lines.append(
        f"left: {estimate['steps_left']:,} Hopper-equivalent steps, about "
        f"{estimate['hours']:.1f} h at {estimate['steps_per_second']:,.0f} steps/s "
        f"({workers} workers)"
    )
    emit({"variants": rows, **estimate, "workers": workers}, "\n".join(lines))
    return 0


def _workers(args, cores: int) -> int:
    """`--workers`, one per core by default; fewer than one is a usage error."""
    workers = cores if args.workers is None else args.workers
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    return workers


def _name(state) -> str:
    return f"{state.experiment.name}/{state.variant.name}"

"""`tl campaign run|measure|status|list`: the paper's experiments at the paper's scale,
written to static/campaign/ as each variant finishes."""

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
    for parser in (run, status, listing, measure):
        parser.add_argument("names", nargs="*", help="only these experiments (default: all)")
        parser.add_argument("--out", help="where results go (default: static/campaign)")
        parser.add_argument("--json", action="store_true")
    add_store_options(run)
    add_executor_options(run)
    status.add_argument("--workers", type=int, help="for the estimate (default: one per core)")


def cmd_campaign(args: argparse.Namespace, emit) -> int:
    import os

    from tl_core.campaign import runner
    from tl_core.campaign.experiments import BY_NAME, EXPERIMENTS
    from tl_core.shipped import STATIC_DIR

    unknown = [name for name in args.names if name not in BY_NAME]
    if unknown:
        raise UsageError(f"unknown experiment {unknown[0]!r}; known: {', '.join(BY_NAME)}")
    # all: the paper's programme; by name, investigations too
    chosen = [BY_NAME[name] for name in dict.fromkeys(args.names)] if args.names else EXPERIMENTS
    out = Path(args.out) if args.out else STATIC_DIR / "campaign"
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
        return _status(args, emit, runner, chosen, out, os.cpu_count() or 1)
    if args.action == "measure":
        items = [s for s in runner.states(out, chosen) if s.state == "unmeasured"]
        say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.json else print
        written = []
        for item in items:
            say(f"{_name(item)}: measuring ({item.experiment.measure})")
            written.append(str(runner.measure_variant(item, out)))
        emit({"written": written}, f"{len(written)} variants measured")
        return 0
    from tl_core.cli.common import open_manager

    manager = open_manager(args, tasks=10_000)
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.json else print
    try:
        written = runner.run(manager, chosen, out, say)
    finally:
        manager.close()
    left = [s for s in runner.states(out, chosen) if s.state != "done"]
    emit(
        {"written": [str(p) for p in written], "left": [_name(s) for s in left]},
        f"{len(written)} variants written; {len(left)} left",
    )
    return 0 if not left else 1


def _status(args, emit, runner, chosen, out: Path, cores: int) -> int:
    from tl_core.campaign.experiments import EXPERIMENTS

    workers = cores if args.workers is None else args.workers
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    items = runner.states(out, chosen)
    everything = runner.states(out, EXPERIMENTS)  # the rate measured over all that is written
    estimate = runner.estimate(items, out, workers, everything)
    rows = [
        {"variant": _name(s), "figure": s.experiment.figure, "state": s.state, "steps": s.steps}
        for s in items
    ]
    lines = [
        f"{r['variant']:<40} {r['figure']:<11} {r['state']:<10} {r['steps']:>13,}" for r in rows
    ]
    lines.append(
        f"left: {estimate['steps_left']:,} Hopper-equivalent steps, about "
        f"{estimate['hours']:.1f} h at {estimate['steps_per_second']:,.0f} steps/s "
        f"({workers} workers)"
    )
    emit({"variants": rows, **estimate, "workers": workers}, "\n".join(lines))
    return 0


def _name(state) -> str:
    return f"{state.experiment.name}/{state.variant.name}"

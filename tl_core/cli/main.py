"""The `tl` command.

Bad input gets one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from tl_core.cli.campaign import add_campaign_parser, cmd_campaign
from tl_core.cli.common import RunFailed, UsageError, add_executor_options, add_store_options
from tl_core.cli.format import format_result
from tl_core.cli.probe import add_probe_parser, cmd_probe
from tl_core.cli.runs import add_runs_parser, cmd_runs
from tl_core.cli.static import add_static_parser, cmd_static
from tl_core.cli.train import cmd_eval, cmd_sweep, cmd_train
from tl_core.envs.factory import EnvError
from tl_core.presets import PRESETS, PresetError, parse_env_options
from tl_core.runs.store import StoreError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def _seed_list(text: str) -> list[int]:
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not seeds:
        raise argparse.ArgumentTypeError("the seed list is empty")
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"the seed list repeats a seed: {text!r}")
    if any(seed < 0 for seed in seeds):
        raise argparse.ArgumentTypeError("seeds must be non-negative")
    return seeds


Command = Callable[[argparse.Namespace, Callable[[Any, str], None]], int]
# Another package's commands: a function adding subparsers, and the handlers by name. The
# dashboard adds `tl serve` this way, so that tl_core never imports it.
Extension = tuple[Callable[[Any, type], None], dict[str, Command]]


def build_parser(extensions: Sequence[Extension] = ()) -> argparse.ArgumentParser:
    parser = _Parser(prog="tl", description="Time limits in reinforcement learning.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add_commands, _ in extensions:
        add_commands(commands, _Parser)

    solve = commands.add_parser("solve", help="exact dynamic-programming answer for a tabular env")
    solve.add_argument("env_id")
    solve.add_argument("--T", type=_int, dest="time_limit", help="time limit (default: the env's)")
    solve.add_argument("--gamma", type=_finite_float, help="discount (default: the env's)")
    solve.add_argument(
        "--objective",
        default="time-limited",
        choices=("time-limited", "time-unlimited", "time-unaware"),
    )
    solve.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an environment option, e.g. rows=7",
    )
    solve.add_argument("--json", action="store_true")

    train = commands.add_parser("train", help="train a preset (or any Gymnasium env with --env)")
    train.add_argument("preset", nargs="?", help="a preset name (tl presets lists them)")
    train.add_argument("--env", dest="env_id", help="train PPO on this Gymnasium env instead")
    train.add_argument("--steps", type=_int, help="shortcut for --set steps=N")
    train.add_argument("--agent", default="standard", help="standard, ta, peb or ta+peb")
    train.add_argument("--seeds", type=_int, help="use the first N seeds of the preset")
    train.add_argument("--seed-list", type=_seed_list, help="explicit seeds, e.g. 0,1000")
    train.add_argument("--T", type=_int, dest="time_limit", help="shortcut for --set time_limit=N")
    train.add_argument("--gamma", type=_finite_float, help="shortcut for --set gamma=G")
    train.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    train.add_argument("--json", action="store_true")
    add_store_options(train)
    add_executor_options(train)

    sweep = commands.add_parser(
        "sweep", help="every agent x seed of a preset, on local workers or Ray"
    )
    sweep.add_argument("preset")
    sweep.add_argument("--agents", default="standard,ta,peb")
    sweep.add_argument(
        "--seeds", type=_seed_list, help="e.g. 0,1000,2000 (default: the preset's seeds)"
    )
    sweep.add_argument("--T", type=_int, dest="time_limit")
    sweep.add_argument("--gamma", type=_finite_float)
    sweep.add_argument("--steps", type=_int)
    sweep.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    sweep.add_argument("--json", action="store_true")
    add_store_options(sweep)
    add_executor_options(sweep)

    add_runs_parser(commands, _Parser)
    add_static_parser(commands, _Parser)
    add_campaign_parser(commands, _Parser)
    add_probe_parser(commands, _Parser)

    reproduce = commands.add_parser(
        "reproduce", help="the paper's figures and claims, measured, in an offline HTML report"
    )
    reproduce.add_argument(
        "figures",
        nargs="*",
        default=["all"],
        help="two-goal, last-moment, queue-of-cars, mujoco-ta, "
        "inverted-pendulum, photo-finish, peb-control, replay, or all",
    )
    mode = reproduce.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick", action="store_true", help="fewer seeds and steps (labelled so in the report)"
    )
    mode.add_argument(
        "--train",
        action="store_true",
        help="train the PPO runs missing from static/campaign (default: report them missing)",
    )
    reproduce.add_argument(
        "--seeds",
        type=_seed_list,
        help="e.g. 0,1000 (default: the paper's 0, 1000, ..., 9000; --quick: fewer)",
    )
    reproduce.add_argument("--out", required=True, help="the report's directory")
    reproduce.add_argument("--json", action="store_true")
    add_store_options(reproduce)
    add_executor_options(reproduce)

    evaluate = commands.add_parser("eval", help="evaluate a PPO checkpoint")
    evaluate.add_argument("checkpoint")
    evaluate.add_argument(
        "--T",
        type=_int,
        dest="time_limit",
        help="episode limit (default: the checkpoint's evaluation limit)",
    )
    evaluate.add_argument("--episodes", type=_int, default=10)
    evaluate.add_argument("--seed", type=_int, default=0)
    evaluate.add_argument("--json", action="store_true")

    presets = commands.add_parser("presets", help="list the presets")
    presets.add_argument("--json", action="store_true")

    commands.add_parser("demo", help="a short demonstration of both ideas in the terminal")
    return parser


def main(argv: Sequence[str] | None = None, extensions: Sequence[Extension] = ()) -> int:
    parser = build_parser(extensions)
    _interrupt_on_sigterm()
    handlers = dict(COMMANDS)
    for _, extra in extensions:
        handlers.update(extra)
    try:
        args = parser.parse_args(argv)
        as_json = getattr(args, "json", False)
        return handlers[args.command](args, lambda result, text: _emit(result, as_json, text))
    except (UsageError, PresetError, EnvError) as error:
        print(f"tl: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except (RunFailed, StoreError) as error:
        print(f"tl: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("tl: interrupted", file=sys.stderr)
        return 130


def _interrupt_on_sigterm() -> None:
    """A SIGTERM (a session's end, `kill`) stops a command as Ctrl-C does: its run manager
    closes, so runs still going are marked interrupted and can go on from their
    checkpoints."""
    import signal
    import threading

    def interrupt(signum, frame) -> None:
        raise KeyboardInterrupt

    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, interrupt)


def _emit(result: Any, as_json: bool, text: str) -> None:
    if as_json:
        json.dump(result, sys.stdout, allow_nan=False, default=_json_default)
        sys.stdout.write("\n")
    else:
        print(text)


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, tuple | set | frozenset):
        return list(value)
    raise TypeError(f"cannot encode {type(value).__name__}")


def cmd_solve(args: argparse.Namespace, emit) -> int:
    from tl_core.solve import solve

    env_kwargs = parse_env_options(args.env_id, args.set)
    result = solve(args.env_id, args.time_limit, args.gamma, args.objective, env_kwargs)
    emit(result, format_result(result))
    return 0


def cmd_reproduce(args: argparse.Namespace, emit) -> int:
    from pathlib import Path

    from tl_core.cli.common import open_manager
    from tl_core.reproduce import FIGURES
    from tl_core.reproduce.run import reproduce

    names = list(FIGURES) if args.figures in (["all"], []) else args.figures
    unknown = [name for name in names if name not in FIGURES]
    if unknown:
        raise UsageError(f"unknown figure {unknown[0]!r}; figures: {', '.join(FIGURES)}, all")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a directory")
    manager = open_manager(args, tasks=8)
    try:
        command = "tl reproduce " + " ".join(sys.argv[2:])
        path, results = reproduce(
            names, manager, args.quick, args.seeds, out, command, train=args.train
        )
    finally:
        manager.close()
    summary = [
        {
            "figure": r.name,
            "title": r.title,
            "settings": r.settings,
            "notes": r.notes,
            "claims": [c.as_json() for c in r.claims],
        }
        for r in results
    ]
    lines = [f"report: {path}"]
    for r in results:
        for c in r.claims:
            shown = c.verdict if c.holds else c.verdict.upper()
            lines.append(f"  {shown:<12} {r.name}: {c.measured}")
        lines += [f"  note   {r.name}: {note.splitlines()[0]}" for note in r.notes]
    emit({"report": str(path), "figures": summary}, "\n".join(lines))
    return 0


def cmd_presets(args: argparse.Namespace, emit) -> int:
    rows = [
        {"name": p.name, "kind": p.kind, "description": p.description, "seeds": list(p.seeds)}
        for p in PRESETS.values()
    ]
    text = "\n".join(f"{row['name']:<28} {row['description']}" for row in rows)
    emit(rows, text)
    return 0


def cmd_demo(args: argparse.Namespace, emit) -> int:
    from tl_core.demo import run_demo

    run_demo()
    return 0


COMMANDS = {
    "solve": cmd_solve,
    "train": cmd_train,
    "sweep": cmd_sweep,
    "eval": cmd_eval,
    "runs": cmd_runs,
    "static": cmd_static,
    "campaign": cmd_campaign,
    "reproduce": cmd_reproduce,
    "presets": cmd_presets,
    "demo": cmd_demo,
    "probe": cmd_probe,
}

"""`tl probe TARGET`: which treatment of time limits does a learner implement?"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from tl_core.cli.common import UsageError, add_store_options

TARGETS_HELP = (
    "tl:standard, tl:ta, tl:peb, tl:ta+peb (our PPO); tl:q-standard, tl:q-ta, tl:q-peb, "
    "tl:q-ta+peb (our tabular Q-learning); sb3:PPO, sb3:A2C, sb3:DQN, sb3:SAC "
    "(Stable-Baselines3); or module:function, a factory of your own (see "
    "tl_core/probe/protocol.py), imported with the current directory on sys.path"
)


def add_probe_parser(commands, parser_class: type) -> None:
    probe = commands.add_parser(
        "probe",
        help="which treatment of time limits a learner implements, measured on probe envs",
        description="Train TARGET on purpose-built probe environments, read its values along "
        "real episodes, and compare them with each treatment's exact answer.",
    )
    probe.add_argument("target", nargs="?", help=TARGETS_HELP)
    probe.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a setting of the target: our agents' config fields, SB3's keyword arguments "
        "(dotted keys nest: replay_buffer_kwargs.handle_timeout_termination=false); values "
        "are JSON where they parse, else strings",
    )
    probe.add_argument("--steps", type=int, help="training steps per probe and seed")
    probe.add_argument("--seeds", type=int, default=3, help="seeds 0, 1000, ... (at least 3)")
    probe.add_argument(
        "--probes",
        help="a comma-separated subset of constant, calibration, last-state, "
        "terminal-at-limit (the constant probe always runs; default: all)",
    )
    probe.add_argument(
        "--list", action="store_true", help="print the stored probe results instead (no TARGET)"
    )
    probe.add_argument("--json", action="store_true")
    add_store_options(probe)


def probe_code_version() -> str:
    """A hash of the probe code's sources: a result measured by other code is another row."""
    import tl_core.probe

    sources = sorted(Path(tl_core.probe.__file__).parent.glob("*.py"))
    digest = hashlib.sha256()
    for source in sources:
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()[:12]


def stored_form(result_json: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A result as the store keeps it: with the settings given on top of the target's
    defaults (`--set`), the probe code's version and when it was made."""
    return {
        **result_json,
        "overrides": overrides,
        "code_version": probe_code_version(),
        "created": time.time(),
    }


def open_store(path: str | None):
    from tl_core.runs.store import RunStore, StoreError

    try:
        return RunStore(path)
    except StoreError as error:
        raise UsageError(str(error)) from None


def yes_no(value: bool | None) -> str:
    return {True: "yes", False: "no", None: "undetermined"}[value]


def flat_settings(settings: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested settings as the dotted keys `--set` takes."""
    flat: dict[str, Any] = {}
    for key, value in settings.items():
        if isinstance(value, dict) and value:
            flat.update(flat_settings(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def overrides_text(result: dict[str, Any]) -> str:
    """The settings a stored result was given on top of its target's defaults."""
    overrides = flat_settings(result.get("overrides") or {})
    if not overrides:
        return "default settings"
    return " ".join(f"{key}={json.dumps(value)}" for key, value in sorted(overrides.items()))


LIST_COLUMNS = ("target", "settings", "bootstraps", "time-aware", "steps x seeds", "seconds")


def list_row(row: dict[str, Any]) -> tuple[str, ...]:
    result = row["result"]
    shipped = " (shipped)" if row["shipped"] else ""
    return (
        result["target"] + shipped,
        overrides_text(result),
        yes_no(result["bootstraps_at_truncation"]),
        yes_no(result["time_aware"]),
        f"{result['steps']:,} x {len(result['seeds'])}",
        f"{result['seconds']:.1f}",
    )


def list_text(rows: list[dict[str, Any]]) -> str:
    """The stored results, newest first: a line of columns, then the verdict under it."""
    if not rows:
        return "no probe results stored (tl probe TARGET measures one)"
    cells = [LIST_COLUMNS, *(list_row(row) for row in rows)]
    widths = [max(len(line[i]) for line in cells) for i in range(len(LIST_COLUMNS))]
    lines = ["  ".join(f"{h:<{w}}" for h, w in zip(LIST_COLUMNS, widths, strict=True))]
    for row, line in zip(rows, cells[1:], strict=True):
        lines.append("  ".join(f"{c:<{w}}" for c, w in zip(line, widths, strict=True)))
        lines.append(f"    {row['result']['verdict']}")
    return "\n".join(lines)


def cmd_probe_list(args: argparse.Namespace, emit) -> int:
    if args.target is not None:
        raise UsageError("tl probe --list takes no TARGET: it prints what the store holds")
    if args.set or args.steps is not None or args.probes is not None:
        raise UsageError("tl probe --list takes only --store and --json")
    store = open_store(args.store)
    try:
        rows = store.probe_results()
    finally:
        store.close()
    emit(rows, list_text(rows))
    return 0


def cmd_probe(args: argparse.Namespace, emit) -> int:
    from tl_core.probe.run import MAX_SEEDS, MIN_SEEDS, probe
    from tl_core.probe.settings import ProbeError, parse_settings

    if args.list:
        return cmd_probe_list(args, emit)
    if args.target is None:
        raise UsageError("tl probe needs a TARGET (or --list for the stored results)")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())  # a module:function target lives where tl runs
    if not MIN_SEEDS <= args.seeds <= MAX_SEEDS:
        raise UsageError(f"--seeds must be in [{MIN_SEEDS}, {MAX_SEEDS}], got {args.seeds}")
    probes = None
    if args.probes is not None:
        probes = [name.strip() for name in args.probes.split(",") if name.strip()]
    seeds = [1000 * i for i in range(args.seeds)]

    def announce(name: str) -> None:
        if not args.json:
            print(f"  training on the {name} probe ...", file=sys.stderr, flush=True)

    store = open_store(args.store)  # before training: a store that cannot open fails at once
    try:
        settings = parse_settings(args.set)
        result = probe(args.target, settings, args.steps, seeds, probes, on_run=announce)
        store.add_probe_result(stored_form(result.to_json(), settings))
    except ProbeError as error:
        raise UsageError(str(error)) from None
    finally:
        store.close()
    emit(result.to_json(), result.to_text())
    return 0

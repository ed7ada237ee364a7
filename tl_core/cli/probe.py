"""`tl probe TARGET`: which treatment of time limits does a learner implement?"""

from __future__ import annotations

import argparse
import os
import sys

from tl_core.cli.common import UsageError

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
    probe.add_argument("target", help=TARGETS_HELP)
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
    probe.add_argument("--json", action="store_true")


def cmd_probe(args: argparse.Namespace, emit) -> int:
    from tl_core.probe.run import MAX_SEEDS, MIN_SEEDS, probe
    from tl_core.probe.settings import ProbeError, parse_settings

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

    try:
        settings = parse_settings(args.set)
        result = probe(args.target, settings, args.steps, seeds, probes, on_run=announce)
    except ProbeError as error:
        raise UsageError(str(error)) from None
    emit(result.to_json(), result.to_text())
    return 0

"""What the `tl` commands share: the two errors they report, the store and executor options,
and the run manager they open."""

from __future__ import annotations

import argparse
import math

from tl_core.presets import Preset
from tl_core.runs.manager import DEFAULT_GROUP_SIZE
from tl_core.time_limits import Switches


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit code 2."""


class RunFailed(Exception):
    """A run ended failed or cancelled: reported, exit code 1."""


def add_store_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--store", help="the run store (default: runs.sqlite in the data dir)")


MAX_GROUP_SIZE = 1024


def add_executor_options(parser: argparse.ArgumentParser, groups: bool = True) -> None:
    parser.add_argument("--executor", choices=("local", "ray"), default="local")
    parser.add_argument("--ray-address", help="join this Ray cluster (default: start one)")
    parser.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    parser.add_argument("--force", action="store_true", help="retrain even if stored")
    if groups:
        parser.add_argument(
            "--group-size",
            type=int,
            help="PPO seeds trained together in one process (default: "
            f"{DEFAULT_GROUP_SIZE}); the numbers are each seed's alone",
        )


def group_size_of(args: argparse.Namespace) -> int:
    size = getattr(args, "group_size", None)
    if size is None:
        return DEFAULT_GROUP_SIZE
    if size < 1:
        raise UsageError(f"--group-size must be at least 1, got {size}")
    if size > MAX_GROUP_SIZE:
        raise UsageError(f"--group-size must be at most {MAX_GROUP_SIZE}, got {size}")
    return size


def task_count(preset: Preset, configs: int, seeds: int, group_size: int) -> int:
    """The tasks the manager makes of `configs` x `seeds` new runs: a tabular config's seeds
    share one, a PPO config's seeds one per group."""
    per_config = 1 if preset.kind == "tabular" else math.ceil(seeds / group_size)
    return configs * per_config


def open_manager(args: argparse.Namespace, tasks: int = 1):
    """A run manager for the command; with local workers, no more of them than `tasks`."""
    from tl_core.runs import RunManager

    workers = args.workers
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    group_size = group_size_of(args)
    if workers is None and args.executor == "local":
        import os

        workers = max(1, min(os.cpu_count() or 1, tasks))
    try:
        return RunManager(
            args.store,
            executor=args.executor,
            workers=workers,
            ray_address=args.ray_address,
            group_size=group_size,
        )
    except RuntimeError as error:  # StoreError, or Ray missing
        raise UsageError(str(error)) from None


def parse_agent(name: str) -> Switches:
    """`--agent`: standard, ta, peb or ta+peb."""
    try:
        return Switches.parse(name)
    except ValueError as error:
        raise UsageError(str(error)) from None

"""The nearest stored result, for settings nothing is stored for: what a PPO view shows
instead of training on open.

A stand-in is a finished run of the same kind, agent, environment and algorithm version whose
config differs least from the one asked for (same preset first, then the nearest seeds). Its
differences are said in words, so the reader knows what is shown is not what was asked.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from tl_core.runs import RunSpec
from tl_core.runs.spec import key_config

SETTING_NAMES = {
    "gamma": "γ",
    "time_limit": "T",
    "steps": "training steps",
    "env_kwargs": "environment options",
}


@dataclass(frozen=True)
class Difference:
    name: str
    stored: Any
    asked: Any

    def __str__(self) -> str:
        return f"{setting_text(self.name, self.stored)} (asked: {self.asked})"


@dataclass(frozen=True)
class StandIn:
    specs: tuple[RunSpec, ...]  # the stored runs shown, in seed order
    differences: tuple[Difference, ...]

    def describe(self) -> str:
        """Every difference, for the panel."""
        if not self.differences:
            return "the same settings, other seeds"
        return "trained with " + ", ".join(str(d) for d in self.differences)

    def short(self) -> str:
        """The main differences, for a label in the scene."""
        named = [d for d in self.differences if d.name in SETTING_NAMES] or self.differences
        shown = ", ".join(setting_text(d.name, d.stored) for d in named[:2])
        return f"nearest stored: {shown}" if shown else "nearest stored: other seeds"


def setting_text(name: str, value: Any) -> str:
    shown = f"{value:,}" if isinstance(value, int) and not isinstance(value, bool) else value
    return f"{SETTING_NAMES.get(name, name)}={shown}"


def differences(stored: dict[str, Any], asked: dict[str, Any]) -> tuple[Difference, ...]:
    stored, asked = key_config(stored), key_config(asked)
    names = sorted(set(stored) | set(asked), key=lambda n: (n not in SETTING_NAMES, n))
    return tuple(
        Difference(name, stored.get(name), asked.get(name))
        for name in names
        if stored.get(name) != asked.get(name)
    )


def spec_of(row: dict[str, Any]) -> RunSpec:
    """The spec of a stored run (its key is the row's)."""
    return RunSpec(row["preset"], row["kind"], row["agent"], int(row["seed"]), row["config"])


def nearest_stored(rows: Sequence[dict[str, Any]], asked: Sequence[RunSpec]) -> StandIn | None:
    """Among finished `rows` (the store's), the runs of the config nearest to `asked` (one
    variant's specs, all of one config), as many as were asked for; None when no stored run
    has the same kind, agent, environment and version."""
    if not asked:
        return None
    first = asked[0]
    candidates = [
        row
        for row in rows
        if row["status"] == "done"
        and (row["kind"], row["agent"], row["version"]) == (first.kind, first.agent, first.version)
        and row["config"].get("env_id") == first.config.get("env_id")
    ]
    if not candidates:
        return None
    wanted_seeds = [spec.seed for spec in asked]

    def distance(row: dict[str, Any]) -> tuple:
        return (
            len(differences(row["config"], first.config)),
            row["preset"] != first.preset,
            min(abs(int(row["seed"]) - seed) for seed in wanted_seeds),
        )

    best = min(candidates, key=distance)
    same_config = [row for row in candidates if row["config"] == best["config"]]
    chosen: dict[int, dict[str, Any]] = {}
    for row in sorted(same_config, key=lambda r: (int(r["seed"]) not in wanted_seeds, r["seed"])):
        chosen.setdefault(int(row["seed"]), row)
    picked = list(chosen.values())[: len(asked)]
    specs = tuple(spec_of(row) for row in sorted(picked, key=lambda r: r["seed"]))
    return StandIn(specs, differences(best["config"], first.config))

"""The runs of `tl probe`: which probe environment, under which time limit, asking what.

Every probe is learned with gamma = 0.9 and a reward of 0.1 a step, so a learner that
bootstraps at truncations values the constant probe at 1 whatever the limit. The constant
probe runs under two limits: a learner bootstraps exactly when its value does not move with
the limit and equals r / (1 - gamma).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

from tl_core.envs.tabular import TabularModel

GAMMA = 0.9
SHORT_LIMIT, LONG_LIMIT = 5, 25
DEFAULT_SEEDS = (0, 1000, 2000)


@dataclass(frozen=True)
class ProbeRun:
    """One probe environment under one time limit."""

    probe: str
    env_id: str
    time_limit: int
    question: str
    reads_last_step: bool = True  # False where episodes rarely reach the limit

    @property
    def name(self) -> str:
        return f"{self.probe} T={self.time_limit}"

    def model(self) -> TabularModel:
        return gym.make(self.env_id).unwrapped.model


CONSTANT_QUESTION = "does the value move with the time limit, and is it r / (1 - gamma)?"
PROBES: dict[str, tuple[ProbeRun, ...]] = {
    "constant": (
        ProbeRun("constant", "tl/ProbeConstant-v0", SHORT_LIMIT, CONSTANT_QUESTION),
        ProbeRun("constant", "tl/ProbeConstant-v0", LONG_LIMIT, CONSTANT_QUESTION),
    ),
    "calibration": (
        ProbeRun(
            "calibration",
            "tl/ProbeCalibration-v0",
            50,
            "the reward scale and discount it learns with; does it bootstrap at terminations?",
            reads_last_step=False,
        ),
    ),
    "last-state": (
        ProbeRun(
            "last-state",
            "tl/ProbeLastState-v0",
            SHORT_LIMIT,
            "does it bootstrap from the final observation or from the reset one?",
        ),
    ),
    "terminal-at-limit": (
        ProbeRun(
            "terminal-at-limit",
            "tl/ProbeTerminalAtLimit-v0",
            SHORT_LIMIT,
            "with terminated and truncated on the same step, does it stop?",
        ),
    ),
}


def probe_runs(names: tuple[str, ...] | None = None) -> list[ProbeRun]:
    """The runs of the named probes (all by default); the constant probe is always among
    them, since the verdict rests on it."""
    names = tuple(PROBES) if names is None else names
    unknown = [name for name in names if name not in PROBES]
    if unknown:
        raise ValueError(f"unknown probe {unknown[0]!r}; probes: {', '.join(PROBES)}")
    chosen = ["constant", *(name for name in PROBES if name in names and name != "constant")]
    return [run for name in chosen for run in PROBES[name]]

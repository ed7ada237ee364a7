"""The exact values each treatment of a time limit converges to, on each probe run.

A learner's value is read at two points of a real episode: the first step (T steps left)
and the last one before the limit (1 step left). For each treatment this module gives the
exact value at both, from `tl_core.exact`: a single number, or for a time-unaware learner
that cuts its returns at truncations a band, from TD(0) to Monte Carlo targets (its fixed
point depends on its lambda: at gamma = 0.9 and T = 20 about 6.9 for TD(0), 6.25 for
lambda = 0.95 and 6.05 for Monte Carlo, against 10 with bootstrapping).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tl_core import exact
from tl_core.envs.probe_constant import PROBE_REWARD, probe_constant_model
from tl_core.envs.tabular import TabularModel
from tl_core.probe.probes import ProbeRun

BOOTSTRAPS = "bootstraps at truncations"
TERMINATES = "treats truncations as terminations"
RESET = "bootstraps from the reset observation"
TIME_AWARE = "time-aware"
STOPS_AT_TERMINATIONS = "stops at terminations"
BOOTSTRAPS_AT_TERMINATIONS = "bootstraps at terminations"
STOPS_WHEN_BOTH = "stops when terminated and truncated"
BOOTSTRAPS_WHEN_BOTH = "bootstraps when terminated and truncated"

LAMBDAS = np.linspace(0.0, 1.0, 11)  # TD(0) ... Monte Carlo


@dataclass(frozen=True)
class Band:
    """An exact value, or the range of them over the learner's lambda."""

    low: float
    high: float

    @classmethod
    def of(cls, values) -> Band:
        values = np.asarray(values, dtype=float)
        return cls(float(values.min()), float(values.max()))

    def distance(self, value: float) -> float:
        return max(self.low - value, value - self.high, 0.0)

    def to_json(self) -> float | list[float]:
        if np.isclose(self.low, self.high, rtol=0, atol=1e-9):
            return round(self.low, 6)
        return [round(self.low, 6), round(self.high, 6)]


@dataclass(frozen=True)
class Answer:
    """A treatment's exact values at the first and the last step of an episode."""

    first: Band
    last: Band | None

    def to_json(self) -> dict:
        last = None if self.last is None else self.last.to_json()
        return {"first_step": self.first.to_json(), "last_step": last}


def episode_states(model: TabularModel, time_limit: int) -> tuple[int, int]:
    """The states of the first and the last step of an episode: in a probe they do not
    depend on chance (`exact.visit_distribution` shows where all the mass is)."""
    visits = exact.visit_distribution(model, exact.uniform_policy(model), time_limit)
    return int(np.argmax(visits[time_limit])), int(np.argmax(visits[1]))


def time_unaware_answer(model, time_limit, gamma, at_truncation, lambdas=LAMBDAS) -> Answer:
    behaviour = exact.uniform_policy(model)
    values = np.array(
        [
            exact.time_unaware_lambda_values(
                model, behaviour, time_limit, gamma, lam, at_truncation
            )
            for lam in lambdas
        ]
    )
    first, last = episode_states(model, time_limit)
    return Answer(Band.of(values[:, first]), Band.of(values[:, last]))


def time_aware_answer(model: TabularModel, time_limit: int, gamma: float) -> Answer:
    """The time-limited value of equation 3, v(s, T - t), whatever the lambda."""
    behaviour = exact.uniform_policy(model)
    v = exact.evaluate_policy(model, behaviour, time_limit, gamma, time_aware=False)
    first, last = episode_states(model, time_limit)
    return Answer(Band.of(v[time_limit, first]), Band.of(v[1, last]))


def at_lambda(treatment: str, lam: float) -> str:
    return f"{treatment}, lambda={lam:g}"


def exact_answers(run: ProbeRun, gamma: float, lam: float | None = None) -> dict[str, Answer]:
    """Each treatment's exact values on `run` (the learner's discount `gamma`); where the
    learner's lambda is known, its own point inside the band too."""
    model, limit = run.model(), run.time_limit
    known = [] if lam is None else [lam]
    if run.probe == "terminal-at-limit":
        # the learner sees one observation until the termination at the limit: the
        # constant probe whose every episode ends in a termination
        seen = probe_constant_model(PROBE_REWARD)
        return {
            STOPS_WHEN_BOTH: time_unaware_answer(seen, limit, gamma, "stop"),
            **{
                at_lambda(STOPS_WHEN_BOTH, x): time_unaware_answer(seen, limit, gamma, "stop", [x])
                for x in known
            },
            BOOTSTRAPS_WHEN_BOTH: time_unaware_answer(seen, limit, gamma, "bootstrap", [0.0]),
            TIME_AWARE: time_aware_answer(seen, limit, gamma),
        }
    if run.probe == "calibration":
        # episodes end by termination long before the limit: every treatment of a
        # truncation gives (nearly) the same value, and the state after a termination looks
        # like the state before it
        correct = [
            time_unaware_answer(model, limit, gamma, at).first for at in ("stop", "bootstrap")
        ]
        looks_alike = probe_constant_model(PROBE_REWARD)
        wrong = time_unaware_answer(looks_alike, limit, gamma, "bootstrap", [0.0]).first
        return {
            STOPS_AT_TERMINATIONS: Answer(
                Band.of([b.low for b in correct] + [b.high for b in correct]), None
            ),
            BOOTSTRAPS_AT_TERMINATIONS: Answer(wrong, None),
            TIME_AWARE: Answer(time_aware_answer(model, limit, gamma).first, None),
        }
    return {
        BOOTSTRAPS: time_unaware_answer(model, limit, gamma, "bootstrap", [0.0]),
        TERMINATES: time_unaware_answer(model, limit, gamma, "stop"),
        **{
            at_lambda(TERMINATES, x): time_unaware_answer(model, limit, gamma, "stop", [x])
            for x in known
        },
        RESET: time_unaware_answer(model, limit, gamma, "reset"),
        TIME_AWARE: time_aware_answer(model, limit, gamma),
    }

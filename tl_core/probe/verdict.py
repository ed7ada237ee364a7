"""The verdict of `tl probe`: one rule, fixed here, from measured and exact values.

Every tolerance is a share of SCALE = r / (1 - gamma) = 1, the constant probe's value with
bootstrapping:

- converged: at every point read, the seeds lie within SEEDS_AGREE of each other, and the
  mean moved by at most SETTLED (+ SETTLED_RELATIVE of itself) over the last quarter of
  the steps. A constant probe that has not converged makes the verdict "not converged".
- a measured value matches a treatment when it lies within MATCH of its exact value (or of
  its band over lambda), at the first and at the last step of an episode.
- time-aware: on the constant probe under the long limit the value falls from the first to
  the last step by more than FALLS_WITH_TIME of itself (a time-unaware value cannot move).
- otherwise the value moves with the limit when the two limits' values differ by more than
  MOVES_WITH_LIMIT of the larger. A learner bootstraps exactly when its value does not move
  and equals r / (1 - gamma); it treats truncations as terminations when its value moves and
  lies in the band of that treatment at both limits. Anything else matches no treatment.
- the calibration probe measures the reward scale and the effective discount; where the
  exact values at the probe's own (gamma = 0.9, scale 1) match no treatment, they are
  recomputed with the measured ones and judged again (the verdict says so).
- the last-state, terminal-at-limit and calibration probes then check the learner against
  what its class should give there (final observation, no bootstrap at a termination).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tl_core.envs.probe_calibration import TERMINATION_PROBABILITY
from tl_core.envs.probe_constant import PROBE_REWARD
from tl_core.probe import answers as a
from tl_core.probe.probes import GAMMA, LONG_LIMIT, SHORT_LIMIT, ProbeRun
from tl_core.probe.reading import Reading

SCALE = PROBE_REWARD / (1 - GAMMA)
MATCH = 0.08
SEEDS_AGREE = 0.1
SETTLED, SETTLED_RELATIVE = 0.03, 0.05
FALLS_WITH_TIME = 0.25
MOVES_WITH_LIMIT = 0.15
NOMINAL_GAMMA_TOLERANCE, NOMINAL_SCALE_TOLERANCE = 0.005, 0.05
POINTS = ("first", "last")


@dataclass
class RunEvidence:
    """One probe run: the values read after 3/4 of the steps and at the end, per seed."""

    run: ProbeRun
    seeds: tuple[int, ...]
    answers: dict[str, a.Answer]
    checkpoint: Reading | None = None
    final: Reading | None = None
    seconds: float = 0.0
    skipped: str | None = None

    def points(self) -> tuple[str, ...]:
        return POINTS if self.run.reads_last_step else ("first",)

    def by_seed(self, point: str, reading: Reading | None = None) -> np.ndarray:
        return np.asarray(getattr(reading or self.final, point), dtype=float)

    def mean(self, point: str) -> float:
        return float(self.by_seed(point).mean())

    def spread(self) -> float:
        return max(float(np.ptp(self.by_seed(p))) for p in self.points())

    def unsettled(self) -> str | None:
        """Why the values have not settled, or None."""
        if not np.all(np.isfinite([self.by_seed(p) for p in self.points()])):
            return "are not finite numbers"
        if self.spread() > SEEDS_AGREE * SCALE:
            most = SEEDS_AGREE * SCALE
            return f"differ by {self.spread():.3f} between seeds (at most {most:.3f})"
        for p in self.points():
            moved = abs(self.mean(p) - float(self.by_seed(p, self.checkpoint).mean()))
            allowed = SETTLED * SCALE + SETTLED_RELATIVE * abs(self.mean(p))
            if moved > allowed:
                return (
                    f"still moved by {moved:.3f} over the last quarter of the steps "
                    f"(at most {allowed:.3f})"
                )
        return None

    def matches(self, answers: dict[str, a.Answer] | None = None) -> list[str]:
        answers = self.answers if answers is None else answers
        return [name for name, answer in answers.items() if self.distance(answer) <= MATCH * SCALE]

    def distance(self, answer: a.Answer) -> float:
        distance = answer.first.distance(self.mean("first"))
        if self.run.reads_last_step and answer.last is not None:
            distance = max(distance, answer.last.distance(self.mean("last")))
        return distance

    def measured_text(self) -> str:
        values = [f"{self.mean(p):.3f}" for p in self.points()]
        return " then ".join(values)

    def to_json(self, effective: dict[str, a.Answer] | None = None) -> dict[str, Any]:
        base = {
            "env": self.run.env_id,
            "time_limit": self.run.time_limit,
            "question": self.run.question,
            "seeds": list(self.seeds),
        }
        if self.skipped is not None:
            return {**base, "skipped": self.skipped}
        measured = {
            f"{p}_step": {
                "mean": round(self.mean(p), 6),
                "by_seed": [round(float(v), 6) for v in self.by_seed(p)],
                "at_three_quarters": round(float(self.by_seed(p, self.checkpoint).mean()), 6),
            }
            for p in self.points()
        }
        result = {
            **base,
            "measured": measured,
            "exact": {name: answer.to_json() for name, answer in self.answers.items()},
            "matches": self.matches(),
            "converged": self.unsettled() is None,
            "seconds": round(self.seconds, 3),
        }
        if self.unsettled() is not None:
            result["not_converged_because"] = f"the values {self.unsettled()}"
        if effective is not None:
            result["exact_at_effective_scale_and_gamma"] = {
                name: answer.to_json() for name, answer in effective.items()
            }
            result["matches_at_effective_scale_and_gamma"] = self.matches(effective)
        return result


@dataclass
class Judgement:
    bootstraps: bool | None
    time_aware: bool | None
    verdict: str
    checks: dict[str, str]
    calibration: dict[str, Any] | None
    effective: dict[str, dict[str, a.Answer]]  # run name -> exact values rescaled


def scaled(answers: dict[str, a.Answer], scale: float) -> dict[str, a.Answer]:
    def band(b: a.Band | None) -> a.Band | None:
        if b is None:
            return None
        return a.Band.of([b.low * scale, b.high * scale])

    return {name: a.Answer(band(x.first), band(x.last)) for name, x in answers.items()}


def effective_answers(run: ProbeRun, gamma: float, scale: float) -> dict[str, a.Answer]:
    return scaled(a.exact_answers(run, gamma), scale)


def text(band: a.Band | None) -> str:
    if band is None:
        return "-"
    if np.isclose(band.low, band.high, atol=5e-4):
        return f"{band.low:.3f}"
    return f"{band.low:.3f}-{band.high:.3f}"


def judge(evidence: list[RunEvidence]) -> Judgement:
    runs = {e.run.name: e for e in evidence if e.skipped is None}
    short, long = runs[f"constant T={SHORT_LIMIT}"], runs[f"constant T={LONG_LIMIT}"]
    for run in (short, long):
        reason = run.unsettled()
        if reason is not None:
            return Judgement(
                None,
                None,
                f"not converged: on the {run.run.name} probe the values {reason}; "
                "train longer (--steps) before judging",
                {},
                None,
                {},
            )
    calibration_run = runs.get("calibration T=50")
    if calibration_run is not None and calibration_run.unsettled() is not None:
        calibration_run = None
    fall = (long.mean("first") - long.mean("last")) / max(abs(long.mean("first")), 1e-9)
    time_aware = fall > FALLS_WITH_TIME
    calibration, gamma, scale = calibrate(short, long, calibration_run, time_aware)

    # at the probe's own discount and reward scale first; the calibration's only where
    # those explain nothing
    effective: dict[str, dict[str, a.Answer]] = {}
    bootstraps, matched, verdict = classify(short, long, time_aware, {}, GAMMA, 1.0)
    if not matched and not nominal(gamma, scale):
        rescaled = {name: effective_answers(e.run, gamma, scale) for name, e in runs.items()}
        found = classify(short, long, time_aware, rescaled, gamma, scale)
        if found[1]:
            effective = rescaled
            bootstraps, matched, verdict = found
            verdict += (
                f", at the effective discount {gamma:.3f} and reward scale {scale:.3f} the "
                f"calibration probe measures (the probe's are {GAMMA} and 1)"
            )
    checks, failures = {}, []
    if matched:
        for e in runs.values():
            if e.run.probe in ("last-state", "terminal-at-limit", "calibration"):
                answers = effective.get(e.run.name, e.answers)
                passed, sentence = check(e, answers, bootstraps, time_aware)
                checks[e.run.probe] = sentence
                if not passed:
                    failures.append(sentence)
    if failures:
        verdict += "; but " + "; and ".join(failures)
    return Judgement(bootstraps, time_aware, verdict, checks, calibration, effective)


def classify(short, long, time_aware: bool, effective, gamma: float, scale: float):
    """(bootstraps, whether a treatment matched, the verdict) from the constant probe."""

    def answers_of(e: RunEvidence) -> dict[str, a.Answer]:
        return effective.get(e.run.name, e.answers)

    ta = {e.run.name: answers_of(e)[a.TIME_AWARE] for e in (short, long)}
    if time_aware:
        if all(a.TIME_AWARE in e.matches(answers_of(e)) for e in (short, long)):
            return (
                False,
                True,
                "time-aware, without bootstrapping at truncations (TA): its value falls with "
                "the remaining time as the time-limited value of equation 3 does, from "
                f"{long.measured_text()} over T={LONG_LIMIT} (exact "
                f"{text(ta[long.run.name].first)} then {text(ta[long.run.name].last)})",
            )
        bootstraps, verdict = time_aware_bootstrap(short, long, ta, gamma, scale)
        return bootstraps, bootstraps is not None, verdict
    v_short, v_long = short.mean("first"), long.mean("first")
    moves = abs(v_long - v_short) / max(abs(v_short), abs(v_long), 1e-9) > MOVES_WITH_LIMIT
    limits = f"{v_short:.3f} at T={SHORT_LIMIT} and {v_long:.3f} at T={LONG_LIMIT}"
    boots = {e.run.name: answers_of(e)[a.BOOTSTRAPS].first for e in (short, long)}
    stops = {e.run.name: answers_of(e)[a.TERMINATES].first for e in (short, long)}
    exact_boot = text(boots[long.run.name])
    stops_text = f"{text(stops[short.run.name])} and {text(stops[long.run.name])}"
    if not moves and all(a.BOOTSTRAPS in e.matches(answers_of(e)) for e in (short, long)):
        return (
            True,
            True,
            f"bootstraps at truncations: on the constant probe its value stays at {limits}, "
            f"the exact r / (1 - gamma) = {exact_boot}; treating truncations as "
            f"terminations would give {stops_text}",
        )
    if moves and all(a.TERMINATES in e.matches(answers_of(e)) for e in (short, long)):
        return (
            False,
            True,
            "treats truncations as terminations: on the constant probe its value moves "
            f"with the limit, {limits}, inside the exact values of a time-unaware learner "
            f"that stops there ({stops_text}, TD(0) to Monte Carlo), not r / (1 - gamma) "
            f"= {exact_boot}",
        )
    return (
        None,
        False,
        f"matches no treatment: on the constant probe its value is {limits} "
        f"({'moving' if moves else 'not moving'} with the limit), against the exact "
        f"{exact_boot} (bootstraps at truncations), {stops_text} (treats them as "
        f"terminations) and {text(ta[short.run.name].first)} and "
        f"{text(ta[long.run.name].first)} (time-aware)",
    )


def nominal(gamma: float, scale: float) -> bool:
    return (
        abs(gamma - GAMMA) <= NOMINAL_GAMMA_TOLERANCE
        and abs(scale - 1.0) <= NOMINAL_SCALE_TOLERANCE
    )


def calibrate(short: RunEvidence, long: RunEvidence, calibration: RunEvidence | None, ta: bool):
    """The effective discount and reward scale (and what they were read from).

    With termination rate p the calibration value is c r / (1 - g (1 - p)); for a learner
    whose constant-probe value does not move with the limit it is c r / (1 - g), so their
    ratio rho gives g = (rho - 1) / (p + rho - 1), then c. Otherwise g is taken as the
    probe's and c from the calibration alone.
    """
    if calibration is None:
        return None, GAMMA, 1.0
    v_cal = calibration.mean("first")
    v_const = (short.mean("first") + long.mean("first")) / 2
    correct = calibration.answers[a.STOPS_AT_TERMINATIONS].first
    p = TERMINATION_PROBABILITY
    steady = abs(long.mean("first") - short.mean("first")) <= MATCH * SCALE
    result = {"calibration_value": round(v_cal, 6), "termination_probability": p}
    if not ta and steady and v_cal > 0 and v_const / v_cal > 1:
        rho = v_const / v_cal
        gamma = (rho - 1) / (p + rho - 1)
        scale = v_const * (1 - gamma) / PROBE_REWARD
        result["read_from"] = "the calibration and constant probes (the value does not move)"
    else:
        gamma = GAMMA
        scale = v_cal / ((correct.low + correct.high) / 2)
        result["read_from"] = f"the calibration probe alone, at the probe's discount {GAMMA}"
    if not 0.0 < gamma < 1.0 or not np.isfinite(scale) or scale <= 0:
        result["effective_discount"] = None
        result["reward_scale"] = None
        return result, GAMMA, 1.0
    result["effective_discount"] = round(gamma, 6)
    result["reward_scale"] = round(scale, 6)
    return result, gamma, scale


def time_aware_bootstrap(short, long, ta, gamma: float, scale: float):
    """TA+PEB: the time-limited value plus gamma^tau times what it puts on no time left,
    V(tau) = r (1 - gamma^tau) / (1 - gamma) + gamma^tau c, c read from the last step."""
    reward = PROBE_REWARD * scale
    fitted = []
    for e in (short, long):
        c = (e.mean("last") - reward) / gamma
        limit = e.run.time_limit
        predicted = ta[e.run.name].first.low + gamma**limit * c
        fitted.append((c, abs(predicted - e.mean("first"))))
    if (
        all(error <= MATCH * SCALE for _, error in fitted)
        and min(abs(c) for c, _ in fitted) > MATCH
    ):
        c = np.mean([c for c, _ in fitted])
        return True, (
            "time-aware and bootstraps at truncations (TA+PEB): its value falls with the "
            f"remaining time, {long.measured_text()} over T={LONG_LIMIT}, as the time-limited "
            f"value plus gamma^tau times the {c:.3f} it puts on no time left (equation 3's "
            "v(s, 0), which is never trained)"
        )
    return None, (
        "matches no treatment: its value falls with the remaining time "
        f"({short.measured_text()} over T={SHORT_LIMIT}, {long.measured_text()} over "
        f"T={LONG_LIMIT}) but not as the time-limited value does (exact "
        f"{text(ta[short.run.name].first)} then {text(ta[short.run.name].last)}, and "
        f"{text(ta[long.run.name].first)} then {text(ta[long.run.name].last)})"
    )


EXPECTED = {  # what a correct learner gives on a check probe, time-aware or not
    "terminal-at-limit": a.STOPS_WHEN_BOTH,
    "calibration": a.STOPS_AT_TERMINATIONS,  # its limit is never reached
}
FAILURES = {
    a.RESET: "bootstraps from the reset observation, not from the final one",
    a.BOOTSTRAPS_WHEN_BOTH: "bootstraps where terminated and truncated come on the same step",
    a.BOOTSTRAPS_AT_TERMINATIONS: "bootstraps at real terminations",
}


def check(e: RunEvidence, answers, bootstraps: bool | None, time_aware: bool) -> tuple[bool, str]:
    """Whether a secondary probe gives what the learner's class should, and the sentence."""
    measured = f"on the {e.run.probe} probe its value is {e.measured_text()}"
    if time_aware and bootstraps and e.run.probe != "calibration":
        return True, f"not judged: {measured}; what it bootstraps from, v(s, 0), is never trained"
    if time_aware and e.run.probe != "calibration":
        expected = a.TIME_AWARE
    elif e.run.probe == "last-state":
        expected = a.BOOTSTRAPS if bootstraps else a.TERMINATES
    else:
        expected = EXPECTED[e.run.probe]
    wanted = answers[expected]
    wanted_text = " then ".join(text(b) for b in (wanted.first, wanted.last) if b is not None)
    if e.unsettled() is not None:
        return True, f"not judged: {measured}, and the values {e.unsettled()}"
    found = e.matches(answers)
    if expected in found:
        return True, f"passes: {measured}, as {expected} gives ({wanted_text})"
    for wrong, sentence in FAILURES.items():
        if wrong in found:
            return False, f"it {sentence}: {measured}, not {wanted_text} ({expected})"
    return False, f"{measured}, which matches no treatment ({expected} gives {wanted_text})"

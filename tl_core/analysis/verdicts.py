"""Does agent A score higher than agent B? One rule for the claims that compare two agents.

Each agent gives one number per seed (a seed's median survival, its final return, ...). The
difference of the means is compared with its standard error, sqrt(se_a^2 + se_b^2), each se the
sample standard deviation (ddof=1) over sqrt(n) (`tl_core.analysis.seeds.mean_and_stderr`):

- "holds" when the difference is more than `SIGNIFICANCE` standard errors above 0,
- "fails" when it is more than `SIGNIFICANCE` standard errors below 0,
- "inconclusive" otherwise, and whenever either agent has fewer than two seeds (its standard
  error is then unknown, not 0).

Seeds whose numbers are all equal have a standard error of 0, so any difference at all then
decides the verdict.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

from tl_core.analysis.seeds import mean_and_stderr

VERDICTS = ("holds", "fails", "inconclusive")
SIGNIFICANCE = 2.0  # standard errors of the difference
FEWEST_SEEDS = 2  # for a standard error (ddof=1)


@dataclass(frozen=True)
class Comparison:
    """Agent A against agent B: their means over seeds, the difference A - B, and the verdict
    on "A is higher" (one of `VERDICTS`)."""

    mean_a: float
    se_a: float
    mean_b: float
    se_b: float
    difference: float
    se: float
    verdict: str

    def as_dict(self) -> dict[str, float | str]:
        return dataclasses.asdict(self)


def verdict_of_margin(margin: float, se: float, seeds: int) -> str:
    """The one rule: "holds" when the claim's margin is more than `SIGNIFICANCE` standard
    errors above 0, "fails" when that far below, "inconclusive" otherwise and with fewer than
    `FEWEST_SEEDS` seeds."""
    if seeds < FEWEST_SEEDS:
        return "inconclusive"
    if margin > SIGNIFICANCE * se:
        return "holds"
    if margin < -SIGNIFICANCE * se:
        return "fails"
    return "inconclusive"


def compare(a: Sequence[float], b: Sequence[float]) -> Comparison:
    """The verdict on "A is higher than B" from one number per seed of each agent."""
    mean_a, se_a = mean_and_stderr(a)
    mean_b, se_b = mean_and_stderr(b)
    difference = mean_a - mean_b
    se = math.hypot(se_a, se_b)
    verdict = verdict_of_margin(difference, se, min(len(a), len(b)))
    return Comparison(mean_a, se_a, mean_b, se_b, difference, se, verdict)


@dataclass(frozen=True)
class Bound:
    """One number per seed against a fixed bound: the mean, its standard error, the verdict."""

    mean: float
    se: float
    bound: float
    verdict: str


def beyond(values: Sequence[float], bound: float, above: bool) -> Bound:
    """The verdict on "the seeds' mean is above (or below) `bound`": "holds" when it is more
    than `SIGNIFICANCE` standard errors on the claimed side, "fails" when that far on the
    other, "inconclusive" otherwise (and with fewer than two seeds)."""
    mean, se = mean_and_stderr(values)
    margin = (mean - bound) if above else (bound - mean)
    return Bound(mean, se, bound, verdict_of_margin(margin, se, len(values)))


def equivalent(a: Sequence[float], b: Sequence[float], tolerance: float) -> Comparison:
    """The verdict on "A and B differ by less than `tolerance`" (an equivalence test):
    "holds" when the difference is inside ±tolerance by `SIGNIFICANCE` standard errors,
    "fails" when it is outside by as much, "inconclusive" otherwise."""
    found = compare(a, b)
    inside = tolerance - abs(found.difference)
    verdict = verdict_of_margin(inside, found.se, min(len(a), len(b)))
    return dataclasses.replace(found, verdict=verdict)

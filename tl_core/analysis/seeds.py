"""Mean ± standard error over seeds: one rule for every table, plot and verdict.

The standard error is the sample standard deviation (ddof=1) over sqrt(n); with fewer than
two seeds it is 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


def mean_and_stderr(values: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """The mean and standard error of one number per seed."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        raise ValueError("no seeds to average")
    if len(values) < 2:
        return float(values.mean()), 0.0
    return float(values.mean()), float(values.std(ddof=1) / np.sqrt(len(values)))


@dataclass(frozen=True)
class SeedAggregate:
    steps: np.ndarray
    mean: np.ndarray
    stderr: np.ndarray
    count: np.ndarray  # seeds behind each point

    def __len__(self) -> int:
        return len(self.steps)


def aggregate_curves(curves: Sequence[Sequence[Mapping[str, Any]]], key: str) -> SeedAggregate:
    """Mean and standard error of `key` over seeds' curves (lists of points with "step"), at
    the steps of the seed that got furthest. A seed whose points sit at other steps is linearly
    interpolated; one that has not reached a step yet is left out there (seeds still
    training), so `count` says how many seeds each point averages. Points without a value
    (None) are skipped."""
    series = []
    for curve in curves:
        points = sorted((float(p["step"]), float(p[key])) for p in curve if p.get(key) is not None)
        if points:
            steps, values = np.array(points).T
            steps, first = np.unique(steps, return_index=True)
            series.append((steps, values[first]))
    if not series:
        empty = np.zeros(0)
        return SeedAggregate(empty, empty, empty, np.zeros(0, dtype=int))
    grid = max(series, key=lambda s: (s[0][-1], len(s[0])))[0]
    values = np.full((len(series), len(grid)), np.nan)
    for row, (steps, ys) in zip(values, series, strict=True):
        inside = (grid >= steps[0]) & (grid <= steps[-1])
        row[inside] = np.interp(grid[inside], steps, ys)
    count = np.sum(~np.isnan(values), axis=0)
    mean = np.nanmean(values, axis=0)
    deviation = np.zeros(len(grid))
    several = count > 1
    if several.any():
        deviation[several] = np.nanstd(values[:, several], axis=0, ddof=1)
    stderr = np.where(several, deviation / np.sqrt(np.maximum(count, 1)), 0.0)
    return SeedAggregate(grid, mean, stderr, count)

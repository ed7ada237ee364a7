"""Colours shared by the views.

Value scales are perceptually uniform and colour-blind safe: viridis for values, cividis
for probabilities (the heat maps and the road strips). The agents' colours are Okabe and
Ito's (`tl_core.time_limits.AGENT_COLORS`), told apart under deuteranopia and protanopia too.
"""

from __future__ import annotations

import numpy as np

from tl_core.time_limits import ALL_SWITCHES

VIRIDIS = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float
)
CIVIDIS = np.array(
    [
        [0, 34, 78],
        [18, 53, 112],
        [59, 73, 108],
        [87, 93, 109],
        [112, 113, 115],
        [138, 134, 120],
        [165, 156, 116],
        [195, 179, 105],
        [225, 204, 85],
        [254, 232, 56],
    ],
    dtype=float,
)  # plotly's "Cividis", so the strips match the heat maps
VARIANT_COLORS = {s.label: s.color for s in ALL_SWITCHES}  # keyed by the lanes' labels


def scale_colors(values: np.ndarray, low: float, high: float, stops: np.ndarray) -> np.ndarray:
    """uint8 RGB per value, linear between the colour `stops` from `low` to `high`."""
    t = np.clip((np.asarray(values, dtype=float) - low) / (high - low), 0.0, 1.0)
    position = t * (len(stops) - 1)
    lower = np.minimum(position.astype(int), len(stops) - 2)
    fraction = (position - lower)[..., None]
    colors = stops[lower] * (1 - fraction) + stops[lower + 1] * fraction
    return colors.round().astype(np.uint8)


def value_colors(values: np.ndarray, low: float, high: float) -> np.ndarray:
    """uint8 RGB per value on a viridis scale from `low` to `high`."""
    return scale_colors(values, low, high, VIRIDIS)


def probability_colors(p: np.ndarray) -> np.ndarray:
    """uint8 RGB per probability on cividis: 0 dark blue, 1 yellow."""
    return scale_colors(p, 0.0, 1.0, CIVIDIS)

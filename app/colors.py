"""Colours shared by the views."""

from __future__ import annotations

import numpy as np

from tl_core.time_limits import ALL_SWITCHES

# viridis at five stops
_STOPS = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float
)
VARIANT_COLORS = {s.label: s.color for s in ALL_SWITCHES}  # keyed by the lanes' labels


def value_colors(values: np.ndarray, low: float, high: float) -> np.ndarray:
    """uint8 RGB per value on a viridis scale from `low` to `high`."""
    t = np.clip((np.asarray(values, dtype=float) - low) / (high - low), 0.0, 1.0)
    position = t * (len(_STOPS) - 1)
    lower = np.minimum(position.astype(int), len(_STOPS) - 2)
    fraction = (position - lower)[..., None]
    colors = _STOPS[lower] * (1 - fraction) + _STOPS[lower + 1] * fraction
    return colors.round().astype(np.uint8)

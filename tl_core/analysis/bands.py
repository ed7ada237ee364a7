"""A mean ± standard error band in a plotly figure, shared by `tl reproduce`'s figures and the
public API's plots (plotly only: importing it imports no torch)."""

from __future__ import annotations

from typing import Any

import numpy as np
import plotly.graph_objects as go


def add_band(
    fig: go.Figure,
    steps: np.ndarray,
    mean: np.ndarray,
    stderr: np.ndarray,
    color: str,
    name: str,
    legend: bool = True,
    **where: Any,
) -> None:
    """The mean as a line in `color`, over a shaded band of ± one standard error; `where`:
    the subplot's `row` and `col`, if any."""
    fig.add_trace(
        go.Scatter(
            x=np.concatenate([steps, steps[::-1]]),
            y=np.concatenate([mean + stderr, (mean - stderr)[::-1]]),
            fill="toself",
            fillcolor=color,
            opacity=0.2,
            line={"width": 0},
            hoverinfo="skip",
            showlegend=False,
        ),
        **where,
    )
    fig.add_trace(
        go.Scatter(x=steps, y=mean, name=name, line={"color": color}, showlegend=legend), **where
    )

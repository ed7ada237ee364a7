"""The InvertedPendulum plot: each agent's V(s_t) in the current episode, beside the return a
perfect balancer would still earn."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import plotly.graph_objects as go

IDEAL_LABEL = "perfect balancer's return"


def values_figure(
    lines: Sequence[tuple[str, tuple[int, int, int], np.ndarray]],
    ideal: np.ndarray,
    time_limit: int,
) -> go.Figure:
    """One line per (label, colour, V(s_t) for t = 0..T, NaN where not reached yet)."""
    figure = go.Figure()
    steps = np.arange(time_limit + 1)
    for label, (r, g, b), values in lines:
        figure.add_trace(
            go.Scatter(
                x=steps,
                y=np.round(values, 3),
                name=f"{label}: V(s_t)",
                mode="lines",
                line={"color": f"rgb({r},{g},{b})", "width": 2.5},
            )
        )
    figure.add_trace(
        go.Scatter(
            x=steps,
            y=np.round(ideal, 3),
            name=IDEAL_LABEL,
            mode="lines",
            line={"color": "rgb(110,110,110)", "dash": "dash", "width": 2},
        )
    )
    figure.update_layout(
        title={"text": f"V(s_t) in the current episode, T = {time_limit}", "x": 0.5},
        xaxis={"title": "step t", "range": [0, time_limit]},
        yaxis={"title": "V(s_t)"},
        legend={"orientation": "h", "y": -0.2},
        margin={"l": 55, "r": 10, "t": 45, "b": 10},
        template="plotly_white",
        font={"size": 13},
    )
    return figure

"""The Last Moment plot: P(jump in A) per remaining time, learned beside the exact answer."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from app.colors import VARIANT_COLORS


def p_jump_figure(
    curves: list[tuple[str, np.ndarray | None, np.ndarray]],
    time_limit: int,
    colors: dict[str, tuple[int, int, int]] | None = None,
) -> go.Figure:
    """Learned (solid) and exact (dashed) P(jump) per remaining time, one colour per agent
    (`colors` by label, else the switches' colours)."""
    figure = go.Figure()
    taus = np.arange(1, time_limit + 1)
    colors = {**VARIANT_COLORS, **(colors or {})}
    for label, learned, correct in curves:
        r, g, b = colors.get(label, (80, 80, 80))
        colour = f"rgb({r},{g},{b})"
        figure.add_trace(
            go.Scatter(
                x=taus,
                y=correct,
                name=f"{label}: exact",
                legendgroup=label,
                showlegend=learned is None,  # else the title says dashed is exact
                mode="lines+markers",
                line={"color": colour, "dash": "dash", "width": 2},
                marker={"symbol": "circle-open", "size": 11},
            )
        )
        if learned is not None:
            figure.add_trace(
                go.Scatter(
                    x=taus,
                    y=learned,
                    name=f"{label}: learned",
                    legendgroup=label,
                    mode="lines+markers",
                    line={"color": colour, "width": 3},
                    marker={"size": 7},
                )
            )
    figure.update_layout(
        title={
            "text": "P(jump in A) by remaining time<br><sub>solid: learned, dashed: exact</sub>",
            "x": 0.5,
        },
        xaxis={"title": "remaining time", "dtick": 1, "range": [0.5, time_limit + 0.5]},
        yaxis={"title": "P(jump)", "range": [-0.05, 1.05]},
        # below the axis title, growing downwards (the margin makes room for it)
        legend={"orientation": "h", "yanchor": "top", "y": -0.34, "x": 0.0},
        margin={"l": 50, "r": 10, "t": 56, "b": 10},
        template="plotly_white",
        font={"size": 13},
    )
    return figure

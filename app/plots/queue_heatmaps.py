"""The Queue of Cars heat maps: P(dangerous) over (slot, remaining time), one panel per agent
and one for the optimum, on cividis (0 dark blue, 1 yellow: perceptually uniform and
colour-blind safe, where the paper's Fig. 2 goes from black to white). Cells where the optimum
is indifferent (the exit is out of reach) carry a mark of their own, a white ×."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core.envs.queue_of_cars import N_SLOTS


def heatmap_figure(
    panels: list[tuple[str, np.ndarray | None]],
    hopeless: np.ndarray,
    time_limit: int,
    title: str = "P(dangerous)",
) -> go.Figure:
    """One heat map per panel over (slot, remaining time), on cividis, with the cells where
    the optimum is indifferent (the exit is out of reach) marked."""
    figure = make_subplots(
        rows=1,
        cols=len(panels),
        shared_yaxes=True,
        horizontal_spacing=0.04,
        subplot_titles=[title for title, _ in panels],
    )
    slots, taus = np.arange(N_SLOTS), np.arange(1, time_limit + 1)
    marked_t, marked_s = np.nonzero(hopeless)
    for column, (_, p) in enumerate(panels, start=1):
        z = np.full((time_limit, N_SLOTS), np.nan) if p is None else p
        figure.add_trace(
            go.Heatmap(
                z=z,
                x=slots,
                y=taus,
                zmin=0.0,
                zmax=1.0,
                colorscale="Cividis",
                xgap=1,
                ygap=1,
                showscale=column == len(panels),
                colorbar={"title": {"text": "P(dang.)"}, "thickness": 10, "len": 0.8},
                hovertemplate="slot %{x}, remaining time %{y}: P(dangerous) %{z:.2f}"
                "<extra></extra>",
            ),
            row=1,
            col=column,
        )
        figure.add_trace(
            go.Scatter(
                x=slots[marked_s],
                y=taus[marked_t],
                mode="markers",
                marker={
                    "symbol": "x",
                    "size": 9,
                    "color": "white",
                    "line": {"width": 1, "color": "rgb(20,20,20)"},
                },
                name="× exit out of reach: both actions equal",
                showlegend=column == 1,
                hoverinfo="skip",
            ),
            row=1,
            col=column,
        )
        figure.update_xaxes(
            title_text="slot", dtick=2, range=[-0.5, N_SLOTS - 0.5], row=1, col=column
        )
    figure.update_yaxes(dtick=2, range=[0.5, time_limit + 0.5])
    figure.update_yaxes(title_text="remaining time", row=1, col=1)
    figure.update_layout(
        title={"text": title, "x": 0.5, "font": {"size": 14}},
        font={"size": 13},
        margin={"l": 45, "r": 5, "t": 60, "b": 10},
        legend={"orientation": "h", "y": -0.22, "font": {"size": 12}},
        plot_bgcolor="rgb(200,200,210)",
        template="plotly_white",
    )
    figure.update_annotations(font_size=13)
    return figure

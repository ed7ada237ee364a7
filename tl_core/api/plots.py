"""Plotly figures of the API's answers: gridworld values and greedy moves, curves with their
standard-error band, lines, bars and heat maps. Each returns a `plotly.graph_objects.Figure`
(show it with `fig.show()`, or let a notebook display it); agents are drawn in the colours
of the dashboard and the report (`agent_color`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import plotly.graph_objects as go
from plotly.colors import qualitative
from plotly.subplots import make_subplots

from tl_core.analysis.bands import add_band
from tl_core.api.exact_answers import TWO_GOAL, model
from tl_core.api.training import Curve
from tl_core.describe import grid_policy, grid_values
from tl_core.time_limits import Switches

ARROWS = {"up": "↑", "down": "↓", "left": "←", "right": "→", "stay": "•"}


def agent_color(agent: str | Switches) -> str:
    """The agent's colour ("standard", "ta", "peb", "ta+peb"): TA blue and PEB green."""
    switches = agent if isinstance(agent, Switches) else Switches.parse(agent)
    return switches.hex_color


def agent_label(agent: str | Switches) -> str:
    """ "Standard", "TA", "PEB" or "TA+PEB"."""
    switches = agent if isinstance(agent, Switches) else Switches.parse(agent)
    return switches.label


def _colors(labels: Iterable[str], colors: Mapping[str, str] | None) -> dict[str, str]:
    """The given colour of each label, else its agent's, else plotly's palette in turn."""
    palette = iter(qualitative.Plotly * 4)
    out = {}
    for label in labels:
        if colors and label in colors:
            out[label] = colors[label]
            continue
        try:
            out[label] = agent_color(label)
        except ValueError:
            out[label] = next(palette)
    return out


def plot_grid_values(
    panels: Mapping[str, np.ndarray], env_id: str = TWO_GOAL, title: str = ""
) -> go.Figure:
    """One heat map per panel of a gridworld's greedy values max_a Q[s, a], each cell labelled
    with its value and greedy move (• stays); goals are marked. For a time-aware table pass
    its row for one remaining time, `q[tau]`."""
    grid = model(env_id)
    rows = grid.grid_shape[0] if grid.grid_shape else 1
    fig = make_subplots(1, len(panels), subplot_titles=list(panels), horizontal_spacing=0.04)
    all_values = [np.asarray(q).max(-1) for q in panels.values()]
    low = min(float(v.min()) for v in all_values)
    high = max(float(v.max()) for v in all_values)
    for column, (q, values) in enumerate(zip(panels.values(), all_values, strict=True), 1):
        shown = grid_values(grid, values)
        moves = grid_policy(grid, np.asarray(q))
        text = [
            [
                ""
                if value is None
                else "goal"
                if move is None
                else f"{value:.1f}<br>{ARROWS.get(move, move)}"
                for value, move in zip(value_row, move_row, strict=True)
            ]
            for value_row, move_row in zip(shown, moves, strict=True)
        ]
        z = [[np.nan if v is None else v for v in row] for row in shown]
        fig.add_trace(
            go.Heatmap(
                z=z,
                text=text,
                texttemplate="%{text}",
                zmin=low,
                zmax=high,
                colorscale="Viridis",
                showscale=column == len(panels),
            ),
            row=1,
            col=column,
        )
        fig.update_yaxes(autorange="reversed", showticklabels=False, row=1, col=column)
        fig.update_xaxes(showticklabels=False, row=1, col=column)
    fig.update_layout(title=title, height=300 + 20 * rows, width=max(420, 300 * len(panels)))
    return fig


def plot_curves(
    curves: Mapping[str, Curve],
    title: str = "",
    x_title: str = "training step",
    y_title: str = "return",
    colors: Mapping[str, str] | None = None,
) -> go.Figure:
    """Each curve's mean as a line over a shaded band of ± one standard error over seeds."""
    fig = go.Figure()
    for label, color in _colors(curves, colors).items():
        curve = curves[label]
        steps, mean, stderr = curve.steps, curve.mean, curve.stderr
        add_band(fig, steps, mean, stderr, color, label)
    fig.update_layout(title=title, xaxis_title=x_title, yaxis_title=y_title, height=400)
    return fig


def plot_lines(
    x: Sequence[float] | np.ndarray,
    lines: Mapping[str, Sequence[float] | np.ndarray],
    title: str = "",
    x_title: str = "",
    y_title: str = "",
    dashed: Iterable[str] = (),
    colors: Mapping[str, str] | None = None,
) -> go.Figure:
    """One line per entry over the same x; the labels in `dashed` are drawn dashed (exact
    answers beside learned ones, say)."""
    dashed = set(dashed)
    fig = go.Figure()
    for label, color in _colors(lines, colors).items():
        y = np.asarray(lines[label])
        line = {"color": color, "dash": "dash"} if label in dashed else {"color": color}
        fig.add_trace(go.Scatter(x=np.asarray(x)[: len(y)], y=y, name=label, line=line))
    fig.update_layout(title=title, xaxis_title=x_title, yaxis_title=y_title, height=400)
    return fig


def plot_bars(
    x: Sequence[float | str] | np.ndarray,
    bars: Mapping[str, Sequence[float] | np.ndarray],
    title: str = "",
    x_title: str = "",
    y_title: str = "",
    colors: Mapping[str, str] | None = None,
) -> go.Figure:
    """Grouped bars, one group per x, one bar per entry."""
    fig = go.Figure(
        [
            go.Bar(x=list(x), y=np.asarray(bars[label]), name=label, marker_color=color)
            for label, color in _colors(bars, colors).items()
        ]
    )
    fig.update_layout(
        title=title, xaxis_title=x_title, yaxis_title=y_title, barmode="group", height=400
    )
    return fig


def plot_heatmaps(
    panels: Mapping[str, np.ndarray],
    title: str = "",
    x_title: str = "",
    y_title: str = "",
    y_start: int = 0,
    zmin: float | None = None,
    zmax: float | None = None,
) -> go.Figure:
    """One heat map per panel of arrays [row, column] on a shared colour scale; row i is
    labelled y_start + i (1 for arrays indexed [tau - 1, ...] by remaining time)."""
    arrays = [np.asarray(a, dtype=float) for a in panels.values()]
    low = min(float(np.nanmin(a)) for a in arrays) if zmin is None else zmin
    high = max(float(np.nanmax(a)) for a in arrays) if zmax is None else zmax
    fig = make_subplots(1, len(panels), subplot_titles=list(panels), shared_yaxes=True)
    for column, array in enumerate(arrays, 1):
        fig.add_trace(
            go.Heatmap(
                z=array,
                y=np.arange(y_start, y_start + array.shape[0]),
                zmin=low,
                zmax=high,
                colorscale="Viridis",
                showscale=column == len(arrays),
            ),
            row=1,
            col=column,
        )
        fig.update_xaxes(title_text=x_title, row=1, col=column)
    fig.update_yaxes(title_text=y_title, row=1, col=1)
    fig.update_layout(title=title, height=420, width=max(420, 320 * len(panels)))
    return fig

"""The plotly pieces the figures share: each agent's colour and name, a mean ± s.e. band, and a
line in one panel of a row of panels."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import plotly.graph_objects as go

from tl_core.analysis.bands import add_band
from tl_core.reproduce.figure import Context, by_agent, mean_curve
from tl_core.runs.spec import RunSpec
from tl_core.time_limits import ALL_SWITCHES

COLORS = {s.name: s.hex_color for s in ALL_SWITCHES}
NAMES = {s.name: s.label for s in ALL_SWITCHES}
VERDICT_COLORS = {"holds": "#137333", "inconclusive": "#9e9e9e", "fails": "#b3261e"}


def band(
    fig: go.Figure,
    steps: np.ndarray,
    mean: np.ndarray,
    stderr: np.ndarray,
    agent: str,
    name: str,
    row: int | None = None,
    col: int | None = None,
    legend: bool = True,
) -> None:
    """The mean as a line in the agent's colour, over a shaded band of ± one standard error."""
    where = {} if row is None else {"row": row, "col": col}
    add_band(fig, steps, mean, stderr, COLORS.get(agent, "#555"), name, legend, **where)


def agent_bands(
    fig: go.Figure, ctx: Context, specs: list[RunSpec], column: int, key: str = "return"
) -> dict[str, np.ndarray]:
    """One band per agent of the runs' `key` curves, in panel `column` of a one-row figure
    (named in the legend on the first panel only); returns each agent's mean curve."""
    means = {}
    for agent, runs in by_agent(specs).items():
        steps, mean, stderr = mean_curve(ctx, runs, key)
        band(fig, steps, mean, stderr, agent, NAMES[agent], 1, column, column == 1)
        means[agent] = mean
    return means


def panel_line(
    fig: go.Figure,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    name: str,
    color: str,
    column: int,
    dash: str | None = None,
) -> None:
    """A line in panel `column` of a one-row figure, named in the legend on the first panel
    only (the panels share their legend)."""
    line = {"color": color} if dash is None else {"color": color, "dash": dash}
    fig.add_trace(
        go.Scatter(x=x, y=y, name=name, line=line, showlegend=column == 1), row=1, col=column
    )

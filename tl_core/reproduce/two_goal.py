"""Fig. 1 (sections 2.2 and 3.1), the Two-Goal Gridworld: the greedy values that standard,
time-aware and PEB Q-learning learn, beside the exact ones, and the paper's claims on them."""

from __future__ import annotations

from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core.analysis.two_goal import exact_q
from tl_core.presets import get_preset, resolve
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, by_agent, env_model
from tl_core.runs.spec import RunSpec
from tl_core.time_limits import PEB, STANDARD, TIME_AWARE


class TwoGoal:
    name, title, paper = "two-goal", "Two-Goal Gridworld", "Fig. 1, sections 2.2 and 3.1"

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("two-goal-gridworld", 10)
        return ctx.specs("two-goal-gridworld", ["standard", "ta", "peb"], self.seeds)

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        model = env_model("tl/TwoGoalGridworld-v0")
        config = resolve(get_preset("two-goal-gridworld"), [])[0]
        limit, gamma = config.time_limit, config.gamma
        tables = {
            agent: np.mean([ctx.arrays(s)["q"] for s in group], 0)
            for agent, group in by_agent(specs).items()
        }
        fixed_point = exact_q(STANDARD, limit, gamma)
        optimum = exact_q(TIME_AWARE, limit, gamma)
        unlimited = exact_q(PEB, limit, gamma)
        fig = make_subplots(
            2,
            3,
            subplot_titles=(
                "Standard (learned)",
                f"TA, {limit} steps left (learned)",
                "PEB (learned)",
                "time-unaware fixed point (exact)",
                "backward induction (exact)",
                "value iteration (exact)",
            ),
            vertical_spacing=0.12,
        )
        grids = [
            tables["standard"].max(-1),
            tables["ta"][limit].max(-1),
            tables["peb"].max(-1),
            fixed_point.max(-1),
            optimum[limit].max(-1),
            unlimited.max(-1),
        ]
        for index, values in enumerate(grids):
            grid = np.where(model.terminal, np.nan, values).reshape(model.grid_shape)
            fig.add_trace(
                go.Heatmap(
                    z=grid[::-1],
                    text=[["" if np.isnan(v) else f"{v:.1f}" for v in row] for row in grid[::-1]],
                    texttemplate="%{text}",
                    colorscale="Viridis",
                    zmin=-3,
                    zmax=50,
                    showscale=index == 0,
                ),
                row=index // 3 + 1,
                col=index % 3 + 1,
            )
        fig.update_layout(height=620, title="Greedy values, row 0 at the top; goals blank")
        fig.update_xaxes(showticklabels=False)
        fig.update_yaxes(showticklabels=False)

        standard = tables["standard"]
        beside = [standard[3].max(), standard[9].max(), standard[15].max(), standard[21].max()]
        error = np.abs(standard - fixed_point)[~model.terminal].max() / np.abs(fixed_point).max()
        unique = [
            (tau, s)
            for tau in range(1, limit + 1)
            for s in np.flatnonzero(~model.terminal)
            if np.sort(optimum[tau, s])[-1] - np.sort(optimum[tau, s])[-2] > 1e-6
        ]
        same = np.mean(
            [tables["ta"][tau, s].argmax() == optimum[tau, s].argmax() for tau, s in unique]
        )
        reach_50 = np.mean(
            [_walk(model, tables["peb"], s) == 4 for s in np.flatnonzero(~model.terminal)]
        )
        claims = [
            ClaimResult(
                "the greedy values of the cells adjacent to the top-right and "
                "bottom-left goals converge to 49 and 19",
                f"standard agent: {', '.join(_fmt(v) for v in beside)} (seed mean)",
                bool(np.allclose(beside, [49, 49, 19, 19], rtol=0.01)),
            ),
            ClaimResult(
                "values from out-of-reach cells leak into its value function",
                f"learned table within {error:.2%} of the exact aliased fixed point "
                f"(centre cell {standard[12].max():.1f}; exact time-limited value "
                f"{optimum[limit, 12].max():.1f})",
                bool(error <= 0.01),
            ),
            ClaimResult(
                "the time-aware agent learns the optimal policy: the closest goal "
                "when there is enough time, stay in place otherwise",
                f"greedy action equals backward induction in {same:.0%} of the "
                f"{len(unique)} (cell, remaining time) pairs with a unique optimum",
                bool(same >= 0.99),
            ),
            ClaimResult(
                "the PEB agent learns to go for the most rewarding goal",
                f"greedy walks reach the 50 goal from {reach_50:.0%} of the cells",
                bool(reach_50 == 1.0),
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"tabular Q-learning, T={limit}, gamma={gamma}, random actions, "
            f"{len(self.seeds)} seeds",
            claims,
            [fig],
        )


def _walk(model: Any, q: np.ndarray, state: int, steps: int = 20) -> int:
    """Where the greedy policy of `q` leads from `state` in at most `steps` steps."""
    for _ in range(steps):
        if model.terminal[state]:
            break
        state = int(model.transitions[state, q[state].argmax()].argmax())
    return state


def _fmt(value: float) -> str:
    return f"{value:.3g}"

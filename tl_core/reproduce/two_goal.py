"""Fig. 1 (sections 2.2 and 3.1), the Two-Goal Gridworld: the greedy values that standard,
time-aware and PEB Q-learning learn, beside the exact ones, and the paper's claims on them."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core.analysis.two_goal import (
    cell_name,
    cells_heading_for_the_far_goal,
    exact_q,
    greedy_walk,
    leaking_cells,
)
from tl_core.analysis.verdicts import beyond
from tl_core.presets import get_preset, resolve
from tl_core.reproduce.figure import (
    ClaimResult,
    Context,
    FigureResult,
    by_agent,
    env_model,
    verdict_of,
)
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

        runs = {
            agent: sorted(group, key=lambda s: s.seed) for agent, group in by_agent(specs).items()
        }
        seeds = [s.seed for s in runs["standard"]]
        per_seed = {agent: [ctx.arrays(s)["q"] for s in group] for agent, group in runs.items()}
        beside = [[q[cell].max() for q in per_seed["standard"]] for cell in (3, 9, 15, 21)]
        converged = np.allclose(np.mean(beside, 1), [49, 49, 19, 19], rtol=0.01)
        leaks = [leaking_cells(q, limit, gamma) for q in per_seed["standard"]]
        leak = beyond([len(cells) for cells in leaks], 0.0, above=True)
        exact_leaks = leaking_cells(fixed_point, limit, gamma)
        far = [cells_heading_for_the_far_goal(q) for q in per_seed["standard"]]
        far_exact = cells_heading_for_the_far_goal(fixed_point)
        unique = [
            (tau, s)
            for tau in range(1, limit + 1)
            for s in np.flatnonzero(~model.terminal)
            if np.sort(optimum[tau, s])[-1] - np.sort(optimum[tau, s])[-2] > 1e-6
        ]
        same = [
            float(np.mean([q[tau, s].argmax() == optimum[tau, s].argmax() for tau, s in unique]))
            for q in per_seed["ta"]
        ]
        reach_50 = [
            float(np.mean([greedy_walk(q, s) == 4 for s in np.flatnonzero(~model.terminal)]))
            for q in per_seed["peb"]
        ]
        claims = [
            ClaimResult(
                "Fig. 1",
                "the greedy values of the cells adjacent to the top-right and "
                "bottom-left goals converge to 49 and 19",
                "the standard agent's greedy value beside each goal, mean over seeds, "
                "within 1% of 49, 49, 19, 19",
                f"standard agent: {', '.join(_fmt(np.mean(v)) for v in beside)} (seed mean)",
                verdict_of(bool(converged)),
                seeds,
                {f"cell {cell_name(c)}": v for c, v in zip((3, 9, 15, 21), beside, strict=True)},
            ),
            ClaimResult(
                "Fig. 1",
                "values from out-of-reach cells leak into its value function",
                "per seed, the cells whose greedy value exceeds the time-limited optimum by "
                "over one step's cost although no goal is within reach of them "
                "(analysis.two_goal.leaking_cells); holds when over 0 by 2 s.e.",
                f"leaking cells: {_names(leaks)}; the exact time-unaware fixed point leaks "
                f"into {', '.join(c.name for c in exact_leaks)} (by "
                f"{np.mean([c.excess for c in exact_leaks]):.1f} on average); the standard "
                f"agent heads for +50 although +20 is nearer from {_names(far)} (exact: "
                f"{', '.join(cell_name(c) for c in far_exact)})",
                leak.verdict,
                seeds,
                {
                    "leaking cells": [float(len(c)) for c in leaks],
                    "cells heading for +50": [float(len(c)) for c in far],
                },
                leak.mean,
                leak.se,
            ),
            ClaimResult(
                "Fig. 1",
                "the time-aware agent learns the optimal policy: the closest goal "
                "when there is enough time, stay in place otherwise",
                f"per seed, the share of the {len(unique)} (cell, remaining time) pairs with a "
                "unique optimum where the greedy action is backward induction's; holds when "
                "every seed has them all",
                f"greedy action equals backward induction in {np.mean(same):.0%} of the pairs",
                verdict_of(min(same) >= 1.0),
                seeds,
                {"agreement": same},
            ),
            ClaimResult(
                "Fig. 1",
                "the PEB agent learns to go for the most rewarding goal",
                "per seed, the share of the cells from which the greedy walk reaches the +50 "
                "goal; holds when every seed reaches it from every cell",
                f"greedy walks reach the 50 goal from {np.mean(reach_50):.0%} of the cells",
                verdict_of(min(reach_50) >= 1.0),
                seeds,
                {"reach +50": reach_50},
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


def _fmt(value: float) -> str:
    return f"{value:.3g}"


def _names(per_seed: list[list]) -> str:
    """The cells named in every seed's list, or how many each seed has when they differ."""
    names = [
        sorted(c.name if hasattr(c, "name") else cell_name(c) for c in cells) for cells in per_seed
    ]
    if all(n == names[0] for n in names):
        return ", ".join(names[0]) or "none"
    return "per seed " + ", ".join(str(len(n)) for n in names)

"""Section 2.1, the Last Moment problem: P(jump in A) of standard and time-aware Q-learning
against the remaining time, beside the exact time-unaware and time-aware optima."""

from __future__ import annotations

import numpy as np
from plotly.subplots import make_subplots

from tl_core import exact
from tl_core.analysis.last_moment import greedy_p_jump
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, env_model, verdict_of
from tl_core.reproduce.plotting import COLORS, NAMES, panel_line
from tl_core.runs.spec import RunSpec


class LastMoment:
    name, title, paper = "last-moment", "The Last Moment problem", "section 2.1"
    limits = (2, 3, 5)

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("last-moment", 10)
        return [
            spec
            for limit in self.limits
            for spec in ctx.specs(
                "last-moment", ["standard", "ta"], self.seeds, [f"time_limit={limit}"]
            )
        ]

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        model = env_model("tl/LastMoment-v0")
        fig = make_subplots(1, len(self.limits), subplot_titles=[f"T = {t}" for t in self.limits])
        plans_ok: dict[int, dict[int, bool]] = {}
        for column, limit in enumerate(self.limits, start=1):
            group = [s for s in specs if s.config["time_limit"] == limit]
            remaining = np.arange(1, limit + 1)
            for agent in ("standard", "ta"):
                runs = [s for s in group if s.agent == agent]
                tables = [ctx.arrays(s)["q"] for s in runs]
                p = np.mean(
                    [np.broadcast_to(greedy_p_jump(t, agent == "ta"), (limit,)) for t in tables], 0
                )
                panel_line(fig, remaining, p, f"{NAMES[agent]}: learned", COLORS[agent], column)
                if agent == "ta":
                    plans_ok[limit] = {
                        s.seed: list(t[1:, 0].argmax(-1)) == [1] + [0] * (limit - 1)
                        for s, t in zip(runs, tables, strict=True)
                    }
            unaware = exact.last_moment_time_unaware_optimum(model, limit, 1.0)
            aware = exact.backward_induction(model, limit, 1.0)[1:, 0].argmax(-1) == 1
            panel_line(
                fig,
                remaining,
                [unaware.p_jump] * limit,
                "time-unaware optimum (exact)",
                COLORS["standard"],
                column,
                dash="dash",
            )
            panel_line(
                fig,
                remaining,
                aware.astype(float),
                "time-aware optimum (exact)",
                COLORS["ta"],
                column,
                dash="dash",
            )
        fig.update_layout(height=360, title="P(jump in A) against the remaining time")
        fig.update_xaxes(title="remaining time")
        at_two = exact.last_moment_time_unaware_optimum(model, 2, 1.0)
        later = [exact.last_moment_time_unaware_optimum(model, t, 1.0).p_jump for t in range(3, 9)]
        plan_by_seed = {
            f"T={limit}": [float(plans_ok[limit][seed]) for seed in self.seeds]
            for limit in self.limits
        }
        every = all(all(v) for v in plan_by_seed.values())
        claims = [
            ClaimResult(
                "section 2.1",
                "the optimal stochastic strategy is to jump 50% of the time when T = 2",
                "the best time-unaware P(jump) at T=2, gamma=1, by exact evaluation on a "
                "fine grid: 0.5 within 1e-3",
                f"best time-unaware P(jump) at T=2: {at_two.p_jump:.3f} "
                f"(return {at_two.value:.3f})",
                verdict_of(abs(at_two.p_jump - 0.5) < 1e-3),
                analytic=True,
            ),
            ClaimResult(
                "section 2.1",
                "and to never jump when T > 2",
                "the best time-unaware P(jump) for T=3..8 by exact evaluation: 0",
                f"best time-unaware P(jump) for T=3..8: {max(later):.3f} at most",
                verdict_of(max(later) == 0.0),
                analytic=True,
            ),
            ClaimResult(
                "section 2.1",
                "a time-aware agent can learn to stay in place for T - 1 steps and then jump",
                "every seed's TA Q-learning table, at each T of "
                f"{', '.join(map(str, self.limits))}: greedy stay at 2..T steps left, "
                "jump at 1 (1 = it does)",
                f"{sum(sum(v) for v in plan_by_seed.values()):.0f} of "
                f"{len(self.seeds) * len(self.limits)} TA Q-learning runs stay T-1 times then "
                "jump",
                verdict_of(every),
                seeds=list(self.seeds),
                per_seed=plan_by_seed,
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"tabular Q-learning, gamma=1, random actions, {len(self.seeds)} seeds",
            claims,
            [fig],
        )

"""Fig. 2 (section 2.3), the Queue of Cars: P(dangerous) of time-aware and standard PPO over
(slot, remaining time), beside the time-limited optimum, and how well each agrees with it."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core.analysis import queue_of_cars
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult
from tl_core.runs.spec import RunSpec


class QueueOfCars:
    name, title, paper = "queue-of-cars", "Queue of Cars", "Fig. 2, section 2.3"

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("queue-of-cars-ppo", 1)
        return ctx.specs("queue-of-cars-ppo", ["ta", "standard"], self.seeds)

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        config = specs[0].config
        limit, gamma = int(config["time_limit"]), float(config["gamma"])
        optimum, _ = queue_of_cars.optimum_p_dangerous(limit, gamma)
        fig = make_subplots(
            1,
            3,
            subplot_titles=("TA-PPO (learned)", "PPO (learned)", "optimum (backward induction)"),
        )
        agreement = {}
        for column, agent in enumerate(("ta", "standard"), start=1):
            group = [s for s in specs if s.agent == agent]
            policies = [ctx.policy(s) for s in group]
            per_seed = [
                queue_of_cars.policy_p_dangerous(pol, limit, agent == "ta") for pol in policies
            ]
            p = np.mean(per_seed, 0)
            agreement[agent] = [queue_of_cars.agreement(q, limit, gamma) for q in per_seed]
            fig.add_trace(_p_dangerous_heatmap(p, limit, showscale=column == 1), row=1, col=column)
        fig.add_trace(_p_dangerous_heatmap(optimum, limit, showscale=False), row=1, col=3)
        fig.update_layout(height=420, title="P(dangerous) by slot (x) and remaining time (y)")
        fig.update_xaxes(title="slot")
        ta, standard = np.mean(agreement["ta"]), np.mean(agreement["standard"])
        claims = [
            ClaimResult(
                "a time-aware PPO agent can optimally adapt to the remaining time and "
                "its distance to the goal",
                f"TA-PPO agrees with the optimum on {ta:.0%} of the reachable cells "
                "with a clear optimal action",
                bool(ta >= 0.9),
            ),
            ClaimResult(
                "time-unaware agents cannot adapt to the remaining time and can only "
                "learn a fixed combination of actions based on the position",
                f"standard PPO agrees on {standard:.0%} (one action per slot at "
                "every remaining time)",
                bool(standard < ta and standard < 0.9),
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, T={limit}, {config['steps']} steps, seeds {self.seeds}",
            claims,
            [fig],
        )


def _p_dangerous_heatmap(p: np.ndarray, limit: int, showscale: bool) -> go.Heatmap:
    """A heatmap of P(dangerous), indexed [remaining time - 1, slot], on a 0 to 1 grey scale."""
    return go.Heatmap(
        z=p,
        x=list(range(9)),
        y=list(range(1, limit + 1)),
        colorscale="Greys_r",
        zmin=0,
        zmax=1,
        showscale=showscale,
    )

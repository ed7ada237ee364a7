"""Fig. 2 (section 2.3), the Queue of Cars: P(dangerous) of time-aware and standard PPO over
(slot, remaining time), beside the time-limited optimum, and how well each agrees with it."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core.analysis import queue_of_cars
from tl_core.analysis.verdicts import beyond, compare
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, verdict_of
from tl_core.runs.spec import RunSpec


class QueueOfCars:
    name, title, paper = "queue-of-cars", "Queue of Cars", "Fig. 2, section 2.3"

    def needs(self, ctx: Context) -> list[RunSpec]:
        if not ctx.quick:
            return ctx.campaign_specs("fig2-queue-of-cars")
        return ctx.specs(
            "queue-of-cars-ppo", ["ta", "standard"], ctx.seeds_for("queue-of-cars-ppo", 1)
        )

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        config = specs[0].config
        limit, gamma = int(config["time_limit"]), float(config["gamma"])
        optimum, _ = queue_of_cars.optimum_p_dangerous(limit, gamma)
        fig = make_subplots(
            1,
            3,
            subplot_titles=("TA-PPO (learned)", "PPO (learned)", "optimum (backward induction)"),
        )
        returns: dict[str, list[float]] = {}
        per_seed_p: dict[str, list[np.ndarray]] = {}
        for column, agent in enumerate(("ta", "standard"), start=1):
            group = sorted((s for s in specs if s.agent == agent), key=lambda s: s.seed)
            per_seed_p[agent] = [
                queue_of_cars.policy_p_dangerous(ctx.policy(s), limit, agent == "ta") for s in group
            ]
            returns[agent] = [
                queue_of_cars.expected_return(p, limit, gamma) for p in per_seed_p[agent]
            ]
            p = np.mean(per_seed_p[agent], 0)
            fig.add_trace(_p_dangerous_heatmap(p, limit, showscale=column == 1), row=1, col=column)
        fig.add_trace(_p_dangerous_heatmap(optimum, limit, showscale=False), row=1, col=3)
        fig.update_layout(height=420, title="P(dangerous) by slot (x) and remaining time (y)")
        fig.update_xaxes(title="slot")
        seeds = sorted({s.seed for s in specs})
        best = queue_of_cars.best_time_unaware(limit, gamma)
        top = queue_of_cars.optimum_return(limit, gamma)
        beyond_unaware = beyond(returns["ta"], best.stochastic_return, above=True)
        ta_better = compare(returns["ta"], returns["standard"])
        spread = queue_of_cars.seed_spread(per_seed_p["standard"])
        claims = [
            ClaimResult(
                "Fig. 2",
                "time-unaware agents cannot adapt to the remaining time: the best of them "
                "falls short of the optimum",
                "the exact return of the time-limited optimum (backward induction) against "
                "the best time-unaware policy (all 512 deterministic ones, then gradient "
                "ascent over stochastic ones)",
                f"optimum {top:.4f}; best time-unaware {best.stochastic_return:.4f} "
                f"(P(dangerous) {best.stochastic_p[0]:.3f} in every slot; the best "
                f"deterministic: {best.deterministic_return:.4f}, "
                f"{best.deterministic_ties} of 512 tie)",
                verdict_of(best.stochastic_return < top - 1e-6),
                analytic=True,
            ),
            ClaimResult(
                "Fig. 2",
                "a time-aware PPO agent can optimally adapt to the remaining time and "
                "its distance to the goal",
                "per seed, the exact expected return of TA-PPO's policy; holds when over the "
                "best time-unaware policy's by 2 s.e.",
                f"TA-PPO {np.mean(returns['ta']):.4f} against the optimum's {top:.4f} and the "
                f"best time-unaware {best.stochastic_return:.4f}",
                beyond_unaware.verdict,
                seeds,
                {"TA-PPO return": returns["ta"]},
                beyond_unaware.mean,
                beyond_unaware.se,
            ),
            ClaimResult(
                "Fig. 2",
                "standard PPO learns various suboptimal strategies depending on the seed",
                "per seed, the exact return of TA-PPO minus standard PPO's, over 0 by 2 s.e. "
                "(suboptimal), and at least two distinct greedy overtaking patterns over the "
                "seeds (various); fails when either is false beyond doubt",
                f"standard PPO {np.mean(returns['standard']):.4f}; "
                f"{spread['distinct_greedy_patterns']} distinct patterns over "
                f"{spread['seeds']} seeds, P(dangerous) varying by "
                f"{spread['mean_std_p_dangerous']:.2f} (std over seeds, mean over cells)",
                _suboptimal_and_various(
                    ta_better.verdict, spread["distinct_greedy_patterns"], spread["seeds"]
                ),
                seeds,
                {"TA-PPO return": returns["ta"], "PPO return": returns["standard"]},
                ta_better.difference,
                ta_better.se,
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, T={limit}, gamma={gamma}, {config['steps']:,} steps, seeds {seeds}",
            claims,
            [fig],
        )


def _suboptimal_and_various(suboptimal: str, patterns: int, seeds: int) -> str:
    """Both parts of the claim: standard PPO below TA-PPO, and not one strategy for all (one
    seed cannot tell)."""
    if suboptimal == "fails" or (seeds >= 2 and patterns < 2):
        return "fails"
    return "inconclusive" if seeds < 2 else suboptimal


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

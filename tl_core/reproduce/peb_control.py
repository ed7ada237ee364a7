"""Fig. 6, partial-episode bootstrapping in control: PEB and standard PPO on Hopper, Walker2d
and the Infinite Cube Pusher, their learning curves, and long evaluations of what they learned."""

from __future__ import annotations

from typing import Any

import numpy as np
from plotly.subplots import make_subplots

from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, by_agent
from tl_core.reproduce.plotting import agent_bands
from tl_core.runs.spec import RunSpec

QUICK_EVALUATION_LIMIT = 10_000  # --quick: survival evaluated up to 10^4 steps, not 10^6


class PEBControl:
    name, title, paper = "peb-control", "Partial-episode bootstrapping in control", "Fig. 6"

    def presets(self, ctx: Context) -> list[str]:
        return ["hopper-peb", "cube-pusher-peb"] + ([] if ctx.quick else ["walker-peb"])

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("hopper-peb", 1)
        return [
            spec
            for preset in self.presets(ctx)
            for spec in ctx.specs(preset, ["peb", "standard"], self.seeds)
        ]

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        presets = self.presets(ctx)
        fig = make_subplots(1, len(presets), subplot_titles=presets)
        claims, notes = [], []
        for column, preset in enumerate(presets, start=1):
            group = [s for s in specs if s.preset == preset]
            metric = group[0].config["metric"]
            key = "discounted_return" if metric == "discounted_return" else "return"
            agent_bands(fig, ctx, group, column, key)
            results = _evaluate_agents(ctx, group)
            claims += _claims(preset, results["peb"], results["standard"])
        if ctx.quick:
            notes.append("--quick: survival evaluated up to 10^4 steps, not 10^6; no Walker2d.")
        fig.update_layout(
            height=380, title="Evaluation (discounted return, or targets) against training steps"
        )
        return FigureResult(
            self.name, self.title, self.paper, f"PPO, seeds {self.seeds}", claims, [fig], notes
        )


def _evaluate_agents(ctx: Context, group: list[RunSpec]) -> dict[str, dict[str, Any]]:
    """Each agent's discounted return, episode length and return, averaged over its runs'
    evaluations at the preset's evaluation time limit (at most 10^4 steps with --quick), and
    that limit."""
    from tl_core.evaluation import evaluate

    config = group[0].config
    limit = int(config["eval_time_limit"] or config["time_limit"])
    if ctx.quick and limit > QUICK_EVALUATION_LIMIT:
        limit = QUICK_EVALUATION_LIMIT
    episodes = 1 if limit > QUICK_EVALUATION_LIMIT else 3
    results: dict[str, dict[str, Any]] = {}
    for agent, runs in by_agent(group).items():
        evaluations = [
            evaluate(
                ctx.policy(s),
                config["env_id"],
                limit,
                agent == "ta",
                episodes,
                12345,
                float(config["gamma"]),
            )
            for s in runs
        ]
        results[agent] = {
            key: float(np.mean([e[key] for e in evaluations]))
            for key in ("discounted_return", "length", "return")
        }
        results[agent]["limit"] = limit
    return results


def _claims(preset: str, peb: dict[str, Any], standard: dict[str, Any]) -> list[ClaimResult]:
    """The paper's claims on one preset, from the PEB and standard agents' evaluations."""
    if preset == "cube-pusher-peb":
        claims = [
            ClaimResult(
                "on the Infinite Cube Pusher our agent drastically outperforms the standard PPO",
                f"targets per {peb['limit']} steps: PEB {peb['return']:.1f}, "
                f"standard {standard['return']:.1f}",
                bool(peb["return"] > standard["return"]),
            )
        ]
    else:
        claims = [
            ClaimResult(
                f"{preset}: partial-episode bootstrapping allows our agent to "
                "significantly outperform the standard PPO",
                f"discounted return: PEB {peb['discounted_return']:.1f}, standard "
                f"{standard['discounted_return']:.1f}; survival: PEB {peb['length']:.0f}, "
                f"standard {standard['length']:.0f} of {peb['limit']} steps",
                bool(peb["discounted_return"] > standard["discounted_return"]),
            )
        ]
    if preset == "hopper-peb":
        claims.append(
            ClaimResult(
                "even if trained with episodes of only 200 steps, the agent with PEB "
                "manages to learn to hop for at least 10^6 time steps",
                f"the PEB hopper hopped {peb['length']:.0f} of {peb['limit']} steps",
                bool(peb["length"] >= peb["limit"]),
            )
        )
    return claims

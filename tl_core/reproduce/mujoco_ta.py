"""Fig. 3 (section 2.4), time-awareness on MuJoCo tasks: the learning curves of time-aware and
standard PPO at discounts 0.99 and 1, and whether time-awareness does better."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core.analysis.verdicts import Comparison, compare
from tl_core.campaign.experiments import FIG3_CHEAP, FIG3_COSTLY
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, by_agent, mean_curve
from tl_core.reproduce.plotting import NAMES, VERDICT_COLORS, band
from tl_core.runs.spec import RunSpec

FIG3_TASKS = (*FIG3_CHEAP, *FIG3_COSTLY)  # the campaign's nine tasks


class MujocoTA:
    name, title, paper = "mujoco-ta", "Time-awareness on MuJoCo tasks", "Fig. 3, section 2.4"

    def needs(self, ctx: Context) -> list[RunSpec]:
        if not ctx.quick:
            return [spec for task in FIG3_TASKS for spec in ctx.campaign_specs(f"fig3-{task}")]
        seeds = ctx.seeds_for("inverted-pendulum", 1)
        return [  # --quick: InvertedPendulum, 150k steps
            spec
            for gamma in ("0.99", "1")
            for spec in ctx.specs(
                "inverted-pendulum",
                ["ta", "standard"],
                seeds,
                ["steps=153600", "eval_every=10240", f"gamma={gamma}"],
            )
        ]

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        groups: dict[tuple[str, float], list[RunSpec]] = {}
        for spec in sorted(specs, key=lambda s: s.seed):
            groups.setdefault((spec.preset, float(spec.config["gamma"])), []).append(spec)
        panels = list(groups)
        columns = min(4, len(panels))
        rows = -(-len(panels) // columns)
        fig = make_subplots(rows, columns, subplot_titles=[f"{p}, γ={g:g}" for p, g in panels])
        claims = []
        differences: dict[str, list[tuple[str, Comparison]]] = {m: [] for m in MEASURES}
        for index, key in enumerate(panels):
            row, column = index // columns + 1, index % columns + 1
            for agent, runs in by_agent(groups[key]).items():
                steps, mean, stderr = mean_curve(ctx, runs)
                band(fig, steps, mean, stderr, agent, NAMES[agent], row, column, index == 0)
            preset, gamma = key
            claims += _task_claims(ctx, groups[key], f"{preset}, γ={gamma:g}", differences)
        fig.update_layout(
            height=260 * rows + 80,
            title="Evaluation return against training steps (mean ± s.e. over seeds)",
        )
        tally = Counter(c.verdict for c in claims)
        notes = [
            "Verdicts over the tasks: "
            + ", ".join(f"{tally[v]} {v}" for v in ("holds", "inconclusive", "fails"))
        ]
        if ctx.quick:
            notes.append("--quick: InvertedPendulum only, 150k steps.")
        else:
            found, investigation_notes = investigations(ctx, differences)
            claims += found
            notes += investigation_notes
        seeds = sorted({s.seed for s in specs})
        steps = sorted({int(s.config["steps"]) for s in specs})
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, {', '.join(f'{n:,}' for n in steps)} steps, seeds {seeds}",
            claims,
            [fig, _differences_figure(differences)],
            notes,
        )


def _task_claims(
    ctx: Context,
    group: list[RunSpec],
    name: str,
    differences: dict[str, list[tuple[str, Comparison]]],
) -> list[ClaimResult]:
    """The claim on one task and discount, on each measure (`MEASURES`): TA minus standard
    over the seeds both agents have. `name` says which runs ("hopper, γ=1")."""
    claims = []
    runs_of = by_agent(group)
    for measure, describe in MEASURES.items():
        per_seed = {
            agent: [MEASURE_OF[measure](ctx.curve(s)) for s in runs]
            for agent, runs in runs_of.items()
        }
        seeds = [s.seed for s in runs_of.get("ta", [])]
        if [s.seed for s in runs_of.get("standard", [])] != seeds:
            continue  # a seed of one agent is missing: nothing to pair it with
        comparison = compare(per_seed["ta"], per_seed["standard"])
        differences[measure].append((name.replace(", ", " "), comparison))
        claims.append(
            ClaimResult(
                "Fig. 3",
                f"{name}: time-awareness (TA) significantly improves the performance and "
                "stability of PPO, especially for a discount of 1",
                f"TA minus standard, {describe}; holds when over 0 by 2 s.e., fails when "
                "under 0 by 2 s.e.",
                _mean_and_se(comparison),
                comparison.verdict,
                seeds,
                per_seed,
                comparison.difference,
                comparison.se,
            )
        )
    return claims


def _mean_and_se(comparison: Comparison) -> str:
    """Both agents' mean ± s.e., to three significant figures of the larger mean (Reacher's
    returns of -4 and -6 keep their decimals, InvertedDoublePendulum's 9348 none)."""
    largest = max(abs(comparison.mean_a), abs(comparison.mean_b), 1e-9)
    digits = max(0, 2 - math.floor(math.log10(largest)))

    def pair(mean: float, se: float) -> str:
        return f"{mean:.{digits}f} ± {se:.{digits}f}"

    return (
        f"TA {pair(comparison.mean_a, comparison.se_a)}, "
        f"standard {pair(comparison.mean_b, comparison.se_b)}"
    )


def investigations(
    ctx: Context, differences: dict[str, list[tuple[str, Comparison]]]
) -> tuple[list[ClaimResult], list[str]]:
    """Fig. 3's claim judged again, by the same rule, on each committed investigation of a
    task where it fails (`why-fig3-...`: both agents, the ten seeds, one thing changed), as a
    claim of its own named after it; a note for each one not run yet."""
    from tl_core.campaign.experiments import BY_NAME, investigations_of

    claims, notes = [], []
    for experiment in investigations_of("Fig. 3"):
        for variant in experiment.variants:
            specs = sorted(ctx.campaign_specs(experiment.name, variant.name), key=lambda s: s.seed)
            label = f"{experiment.name}: {experiment.budget}"
            if not specs or any(ctx.committed(s) is None for s in specs):
                notes.append(f"{label} Not run yet: `tl campaign run {experiment.name}`.")
                continue
            gamma = float(specs[0].config["gamma"])
            name = f"{BY_NAME[experiment.name].preset}, γ={gamma:g}, in {experiment.name}"
            claims += _task_claims(ctx, specs, name, differences)
            notes.append(f"{label} Judged as claims of their own (above).")
    return claims, notes


def final_return(curve: list[dict[str, Any]]) -> float:
    """The evaluation return at the end of training."""
    return float(curve[-1]["return"])


def second_half_return(curve: list[dict[str, Any]]) -> float:
    """The mean evaluation return over the second half of training: a run that collapses on
    the way scores lower than one that stays up, though both may end level."""
    end = curve[-1]["step"]
    return float(np.mean([p["return"] for p in curve if p["step"] >= end / 2]))


MEASURES = {
    "final": "the evaluation return at the end of training",
    "second half": "the mean evaluation return over the second half of training",
}
MEASURE_OF = {"final": final_return, "second half": second_half_return}


def _differences_figure(differences: dict[str, list[tuple[str, Comparison]]]) -> go.Figure:
    """TA minus standard per task, ± 2 standard errors, for each measure."""
    fig = make_subplots(1, len(differences), subplot_titles=list(differences))
    for column, rows in enumerate(differences.values(), start=1):
        colors = [VERDICT_COLORS[c.verdict] for _, c in rows]
        fig.add_trace(
            go.Bar(
                y=[name for name, _ in rows],
                x=[c.difference for _, c in rows],
                error_x={"type": "data", "array": [2 * c.se for _, c in rows]},
                orientation="h",
                marker={"color": colors},
                showlegend=False,
            ),
            row=1,
            col=column,
        )
    fig.update_layout(
        height=max(300, 28 * max((len(r) for r in differences.values()), default=1) + 120),
        title="TA minus standard (± 2 s.e.): green holds, grey inconclusive, red fails",
    )
    return fig

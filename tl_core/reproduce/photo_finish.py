"""Fig. 5 (section 2.4), the Hopper photo finish: where and how each seed's evaluation episodes
end, at γ=0.99 and γ=1, and whether only the time-aware hopper ends its time mid-jump.

The rule (fixed in `tl_core.analysis.photo_finish` before the numbers were in): an episode is
a photo finish when it reaches 0.95 T and ends with the torso pitched forward by over 0.1 rad
or below 0.8 m; a seed does one when half its episodes do; the claim holds when at least 7 of
10 TA seeds do, at most 3 of 10 standard seeds do, and TA's mean final x is ahead.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core.analysis import dive_timing, photo_finish
from tl_core.analysis.verdicts import compare
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, by_agent
from tl_core.reproduce.plotting import COLORS, NAMES
from tl_core.runs.spec import RunSpec

FINISH = photo_finish.FINISH_FRACTION_OF_T
CLAIM = (
    "the time-aware agent learns to jump towards the end of its time in order to maximize its "
    "expected return, resulting in a photo finish, something the time-unaware agent cannot "
    "accurately achieve"
)


class PhotoFinish:
    name, title, paper = "photo-finish", "The Hopper photo finish", "Fig. 5, section 2.4"

    def needs(self, ctx: Context) -> list[RunSpec]:
        if not ctx.quick:
            return ctx.campaign_specs("fig5-photo-finish")
        seeds = ctx.seeds_for("hopper-photo-finish", 1)
        return ctx.specs("hopper-photo-finish", ["ta", "standard"], seeds)

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        gammas = sorted({float(s.config["gamma"]) for s in specs})
        limit = int(specs[0].config["time_limit"])
        fig = make_subplots(
            1,
            2 * len(gammas),
            subplot_titles=[
                title
                for g in gammas
                for title in (f"γ={g:g}: median end step, final x", f"γ={g:g}: last pose")
            ],
        )
        claims, notes = [], []
        for index, gamma in enumerate(gammas):
            group = [s for s in specs if float(s.config["gamma"]) == gamma]
            records = {
                agent: [_record(ctx, s) for s in sorted(runs, key=lambda s: s.seed)]
                for agent, runs in by_agent(group).items()
            }
            if set(records) != {"ta", "standard"}:
                notes.append(f"γ={gamma:g}: only {', '.join(records)} measured")
                continue
            _draw(fig, records, limit, 2 * index + 1, index == 0)
            claims += _claims(records, gamma, limit)
            notes.append(_dive_note(ctx, [s for s in group if s.agent == "ta"], gamma))
        if not ctx.quick:
            claims += investigation_claims(ctx, limit)
            notes += investigation_notes(ctx)
        fig.update_layout(height=420, title=f"Hopper, T={limit}: how the evaluation episodes end")
        seeds = sorted({s.seed for s in specs})
        steps = sorted({int(s.config["steps"]) for s in specs})
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, T={limit}, {', '.join(f'{n:,}' for n in steps)} steps, "
            f"{photo_finish.DEFAULT_EPISODES} evaluation episodes a seed (mean action), "
            f"seeds {seeds}",
            claims,
            [fig],
            notes,
        )


def investigation_notes(ctx: Context) -> list[str]:
    """What each committed investigation of the failing γ=0.99 claim found
    (`tl_core.campaign.experiments.investigations_of`): the TA seeds' photo finishes and end
    steps with one thing changed, beside the same seeds of Fig. 5's own runs."""
    from tl_core.campaign.experiments import investigations_of

    baseline = {
        s.seed: s for s in ctx.campaign_specs("fig5-photo-finish", "gamma0.99") if s.agent == "ta"
    }
    notes = []
    for experiment in investigations_of("Fig. 5"):
        specs = ctx.campaign_specs(experiment.name)
        records = [ctx.evaluation(s) for s in specs]
        label = f"Why γ=0.99 fails, {experiment.name}: {experiment.budget}"
        if not specs or any(r is None for r in records):
            notes.append(f"{label} Not run yet: `tl campaign run {experiment.name}`.")
            continue
        if _judges_the_claim(experiment):
            notes.append(f"{label} Judged as a claim of its own (above).")
            continue
        before = [ctx.evaluation(baseline[s.seed]) for s in specs if s.seed in baseline]
        notes.append(
            f"{label} {_finishes(records)}; Fig. 5's own runs, same seeds: "
            f"{_finishes(before) if before and None not in before else 'not at hand'}."
        )
    return notes


def investigation_claims(ctx: Context, limit: int) -> list[ClaimResult]:
    """Fig. 5's claim at γ=0.99 judged again, by the same rule, on each committed
    investigation that trains both agents (`why-fig5-ppo2-ten-seeds`: the claim as the paper's
    PPO implementation would test it). The claim measured with our defaults stays as it is."""
    from tl_core.campaign.experiments import investigations_of

    claims = []
    for experiment in filter(_judges_the_claim, investigations_of("Fig. 5")):
        specs = ctx.campaign_specs(experiment.name)
        if not specs or any(ctx.evaluation(s) is None for s in specs):
            continue
        records = {
            agent: [_record(ctx, s) for s in sorted(runs, key=lambda s: s.seed)]
            for agent, runs in by_agent(specs).items()
        }
        claims += [judged_in(claim, experiment) for claim in _claims(records, 0.99, limit)]
    return claims


def _judges_the_claim(experiment) -> bool:
    return set(experiment.agents) == {"ta", "standard"}


def judged_in(claim: ClaimResult, experiment) -> ClaimResult:
    """`claim` as judged on `experiment`'s runs: its text names them."""
    gamma, words = claim.claim.split(": ", 1)
    return dataclasses.replace(claim, claim=f"{gamma}, in {experiment.name}: {words}")


def _finishes(records: list[dict[str, Any]]) -> str:
    ends = [r["median_end_step"] for r in records]
    return (
        f"photo finishes {sum(bool(r['photo_finish']) for r in records)} of {len(records)} "
        f"seeds, median end step {np.median(ends):.0f}, final x "
        f"{np.mean([r['mean_final_x'] for r in records]):.2f} m"
    )


def _dive_note(ctx: Context, specs: list[RunSpec], gamma: float) -> str:
    """How much the objective would gain if the TA agents dived at T rather than where they
    fall (`tl_core.analysis.dive_timing`)."""
    from tl_core.campaign.measures import EVAL_SEED

    gains = [
        gain
        for spec in specs
        for gain in dive_timing.dive_gains(
            ctx.policy(spec), spec.config, photo_finish.DEFAULT_EPISODES, EVAL_SEED
        )
    ]
    if not gains:
        return f"γ={gamma:g}: no TA episode falls before T."
    discounted = np.median([g["gain"] for g in gains])
    undiscounted = np.median([g["undiscounted_gain"] for g in gains])
    return (
        f"γ={gamma:g}: {len(gains)} TA episodes fall before T (median step "
        f"{np.median([g['end_step'] for g in gains]):.0f}). Diving at T instead (the same last "
        f"{dive_timing.DIVE_STEPS} steps moved to the limit, the hopping before them kept up "
        f"at its mean reward) would add a median {discounted:.1%} to the return at "
        f"γ={gamma:g}"
        + (f", and {undiscounted:.1%} undiscounted" if gamma < 1 else "")
        + ": how strongly the objective asks for the photo finish."
    )


def _record(ctx: Context, spec: RunSpec) -> dict[str, Any]:
    """The seed's photo-finish record: the campaign's, or measured now."""
    from tl_core.campaign.measures import photo_finish as measure

    record = ctx.evaluation(spec) or measure(ctx.policy(spec), spec.config)
    return {**record, "seed": spec.seed}


def _claims(records: dict[str, list[dict[str, Any]]], gamma: float, limit: int) -> list:
    ta, standard = records["ta"], records["standard"]
    rule = photo_finish.photo_finish_verdict(ta, standard)
    ahead = compare([r["mean_final_x"] for r in ta], [r["mean_final_x"] for r in standard])
    counts_met = (
        rule["ta_photo_finishes"] >= rule["ta_needed"]
        and rule["standard_photo_finishes"] <= rule["standard_allowed"]
    )
    # the rule's "ahead" is judged over seeds: within 2 s.e. it is neither ahead nor behind
    verdict = ahead.verdict if counts_met else "fails"
    seeds = [r["seed"] for r in ta]
    if seeds != [r["seed"] for r in standard]:
        raise ValueError("the TA and standard seeds differ: the per-seed table pairs them")
    per_seed = {
        f"{NAMES[agent]} {column}": [float(r[key]) for r in records[agent]]
        for agent in ("ta", "standard")
        for column, key in (
            ("median end step", "median_end_step"),
            ("photo-finish share", "photo_finish_fraction"),
            ("final x", "mean_final_x"),
        )
    }
    return [
        ClaimResult(
            "Fig. 5",
            f"γ={gamma:g}: {CLAIM}",
            f"photo finish: an episode reaching step {float(FINISH):g} T "
            f"with the torso pitched forward over {photo_finish.FORWARD_PITCH_RAD} rad or "
            f"below {photo_finish.LOW_TORSO_M} m; a seed does one when half its episodes do; "
            f"holds when {rule['ta_needed']} of {rule['ta_seeds']} TA seeds do, at most "
            f"{rule['standard_allowed']} of {rule['standard_seeds']} standard ones do, and "
            "TA's final x is ahead by 2 s.e.",
            f"photo finishes: TA {rule['ta_photo_finishes']} of {rule['ta_seeds']} seeds, "
            f"standard {rule['standard_photo_finishes']} of {rule['standard_seeds']}; median "
            f"end step TA {np.median([r['median_end_step'] for r in ta]):.0f}, standard "
            f"{np.median([r['median_end_step'] for r in standard]):.0f} of {limit}; final x "
            f"TA {ahead.mean_a:.2f} ± {ahead.se_a:.2f} m, standard {ahead.mean_b:.2f} ± "
            f"{ahead.se_b:.2f} m",
            verdict,
            seeds,
            per_seed,
            ahead.difference,
            ahead.se,
        )
    ]


def _draw(
    fig: go.Figure, records: dict[str, list[dict[str, Any]]], limit: int, col: int, legend: bool
) -> None:
    """Left: each seed's median end step against its mean final x. Right: each episode's
    torso height and pitch at its last step, with the photo-finish region."""
    for agent, seeds in records.items():
        color = COLORS[agent]
        fig.add_trace(
            go.Scatter(
                x=[r["median_end_step"] for r in seeds],
                y=[r["mean_final_x"] for r in seeds],
                mode="markers",
                marker={"color": color, "size": 10},
                name=NAMES[agent],
                showlegend=legend,
                text=[f"seed {r['seed']}" for r in seeds],
            ),
            row=1,
            col=col,
        )
        episodes = [e for r in seeds for e in r["episodes"]]
        fig.add_trace(
            go.Scatter(
                x=[e["torso_pitch"] for e in episodes],
                y=[e["torso_height"] for e in episodes],
                mode="markers",
                marker={
                    "color": color,
                    "size": 7,
                    "symbol": ["circle" if e["photo_finish"] else "x" for e in episodes],
                },
                name=f"{NAMES[agent]}: last step of an episode",
                showlegend=False,
            ),
            row=1,
            col=col + 1,
        )
    fig.add_vline(
        x=float(photo_finish.FINISH_FRACTION_OF_T) * limit,
        line={"color": "#888", "dash": "dot"},
        row=1,
        col=col,
    )
    fig.add_vline(
        x=photo_finish.FORWARD_PITCH_RAD, line={"color": "#888", "dash": "dot"}, row=1, col=col + 1
    )
    fig.add_hline(
        y=photo_finish.LOW_TORSO_M, line={"color": "#888", "dash": "dot"}, row=1, col=col + 1
    )
    fig.update_xaxes(title_text="median end step", row=1, col=col)
    fig.update_yaxes(title_text="final x (m)", row=1, col=col)
    fig.update_xaxes(title_text="torso pitch (rad, + forward)", row=1, col=col + 1)
    fig.update_yaxes(title_text="torso height (m)", row=1, col=col + 1)

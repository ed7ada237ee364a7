"""Fig. 6 (section 3.2), partial-episode bootstrapping in control: PEB and standard PPO on
Hopper (trained at T=200 and T=300, and standard at T=1000 as in the figure), Walker2d (T=300)
and the Infinite Cube Pusher (T=50, evaluated on 1000 steps): their learning curves, how long
each seed survives (up to 10^6 steps) and its discounted return, or the targets it reaches."""

from __future__ import annotations

from typing import Any

import numpy as np
from plotly.subplots import make_subplots

from tl_core.analysis.survival import DEFAULT_CAP, survival_record
from tl_core.analysis.verdicts import Comparison, compare
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, by_agent, mean_curve
from tl_core.reproduce.plotting import NAMES, band
from tl_core.runs.spec import RunSpec

QUICK_EVALUATION_LIMIT = 10_000  # survival measured now, not by the campaign: up to 10^4 steps
EXPERIMENTS = ("fig6-hopper", "fig6-walker", "fig6-cube-pusher")
# "learns to hop for at least 10^6 time steps": a seed does when its median episode does; the
# claim holds when this share of the PEB seeds do, fails at or below 1 - this share
SEEDS_THAT_HOP = 0.7
HOPS_WHEN_TRAINED_AT = 200  # the paper claims it of the Hopper trained on 200-step episodes


class PEBControl:
    name, title, paper = "peb-control", "Partial-episode bootstrapping in control", "Fig. 6"

    def needs(self, ctx: Context) -> list[RunSpec]:
        if not ctx.quick:
            return [spec for name in EXPERIMENTS for spec in ctx.campaign_specs(name)]
        seeds = ctx.seeds_for("hopper-peb", 1)
        return [
            spec
            for preset in ("hopper-peb", "cube-pusher-peb")
            for spec in ctx.specs(preset, ["peb", "standard"], seeds)
        ]

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        groups: dict[tuple[str, int], list[RunSpec]] = {}
        for spec in sorted(specs, key=lambda s: s.seed):
            groups.setdefault((spec.preset, int(spec.config["time_limit"])), []).append(spec)
        references = reference_panels(groups)
        panels = [key for key in groups if key not in references]
        fig = make_subplots(1, len(panels), subplot_titles=[f"{p}, T={t}" for p, t in panels])
        claims: list[ClaimResult] = []
        notes: list[str] = []
        for column, key in enumerate(panels, start=1):
            group = groups[key]
            metric = group[0].config["metric"]
            curve_key = "discounted_return" if metric == "discounted_return" else "return"
            for agent, runs in by_agent(group).items():
                steps, mean, stderr = mean_curve(ctx, runs, curve_key)
                band(fig, steps, mean, stderr, agent, NAMES[agent], 1, column, column == 1)
            homed = [ref for ref, home in references.items() if home == key]
            for preset, limit in homed:  # the figure's standard agent at T=1000, in grey
                steps, mean, stderr = mean_curve(ctx, groups[preset, limit], curve_key)
                name = f"{NAMES['standard']} (T={limit})"
                band(fig, steps, mean, stderr, f"standard-T{limit}", name, 1, column)
            agents = by_agent(group)
            if set(agents) != {"peb", "standard"}:
                continue
            records = {a: [_record(ctx, s, notes) for s in runs] for a, runs in agents.items()}
            claims += _claims(key, records, [s.seed for s in agents["peb"]])
            for ref in homed:
                reference = [_record(ctx, s, notes) for s in groups[ref]]
                claims.append(_short_training_claim(key, records["peb"], ref, reference, groups))
        if not ctx.quick:
            notes += investigation_notes(ctx)
        fig.update_layout(
            height=380, title="Evaluation (discounted return, or targets) against training steps"
        )
        seeds = sorted({s.seed for s in specs})
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, seeds {seeds}",
            claims,
            [fig],
            sorted(set(notes)),
        )


def reference_panels(
    groups: dict[tuple[str, int], list[RunSpec]],
) -> dict[tuple[str, int], tuple[str, int]]:
    """Each group of the standard agent alone (Fig. 6's standard PPO "trained with the default
    time limit (T=1000) for comparison"), and the PEB-and-standard panel of the same task it
    is drawn in and compared with: the one with the longest limit below its own. A group with
    no such panel keeps a panel of its own."""
    paired = [key for key, group in groups.items() if set(by_agent(group)) == {"peb", "standard"}]
    homes = {}
    for preset, limit in groups:
        if set(by_agent(groups[preset, limit])) != {"standard"}:
            continue
        below = [key for key in paired if key[0] == preset and key[1] < limit]
        if below:
            homes[preset, limit] = max(below, key=lambda key: key[1])
    return homes


def _short_training_claim(
    key: tuple[str, int],
    peb: list[dict[str, Any]],
    reference_key: tuple[str, int],
    reference: list[dict[str, Any]],
    groups: dict[tuple[str, int], list[RunSpec]],
) -> ClaimResult:
    """ "Training on short interactions is sufficient": PEB trained at the panel's limit
    against standard PPO trained at the reference's longer one, on the same evaluation."""
    (preset, limit), (_, long_limit) = key, reference_key
    found = compare(
        [float(r["mean_discounted_return"]) for r in peb],
        [float(r["mean_discounted_return"]) for r in reference],
    )
    cap = int(peb[0]["cap"])
    return ClaimResult(
        "Fig. 6",
        f"{preset}: trained on {limit}-step episodes, PEB outperforms the standard PPO trained "
        f"with the default time limit (T={long_limit}): training on short interactions is "
        "sufficient",
        f"per seed, the discounted return of evaluation episodes of up to {cap:,} steps: PEB "
        f"(T={limit}) minus standard (T={long_limit}); holds when over 0 by 2 s.e.",
        _survival_result(
            found,
            (f"PEB (T={limit})", f"standard (T={long_limit})"),
            [float(r["median_survival"]) for r in peb],
            [float(r["median_survival"]) for r in reference],
            cap,
        ),
        found.verdict,
        [s.seed for s in groups[key] if s.agent == "peb"],
        {
            f"PEB (T={limit}) discounted return": [r["mean_discounted_return"] for r in peb],
            f"standard (T={long_limit}) discounted return": [
                r["mean_discounted_return"] for r in reference
            ],
        },
        found.difference,
        found.se,
    )


def investigation_notes(ctx: Context) -> list[str]:
    """What each committed investigation of the Hopper's survival found
    (`tl_core.campaign.experiments.investigations_of`), beside Fig. 6's own
    evaluation of the same seeds at T=200."""
    from tl_core.campaign.experiments import investigations_of

    baseline = {(s.agent, s.seed): s for s in ctx.campaign_specs("fig6-hopper", "T200")}
    notes = []
    for experiment in investigations_of("Fig. 6"):
        variant = experiment.variants[0].name
        runs = [
            run
            for run in (ctx.campaign.variant_runs(experiment.name, variant) if ctx.campaign else [])
            if ctx.seeds is None or run.seed in ctx.seeds
        ]
        label = f"Why the hopper falls, {experiment.name}: {experiment.budget}"
        if not runs or any(run.evaluation is None for run in runs):
            notes.append(f"{label} Not run yet: `tl campaign run {experiment.name}`.")
            continue
        specs = [baseline.get((r.agent, r.seed)) for r in runs]
        before = [None if spec is None else ctx.evaluation(spec) for spec in specs]
        if any(b is None for b in before):
            notes.append(f"{label} {_survivals([r.evaluation for r in runs], runs)}.")
            continue
        notes.append(
            f"{label} {_survivals([r.evaluation for r in runs], runs)}; Fig. 6's own "
            f"evaluation of the same seeds: {_survivals(before, runs)}."
        )
    return notes


def _survivals(records: list[dict[str, Any]], runs) -> str:
    """Per agent, the median over seeds of each seed's median survival, and the seeds that
    reach the cap."""
    parts = []
    for agent in sorted({run.agent for run in runs}):
        mine = [rec for rec, run in zip(records, runs, strict=True) if run.agent == agent]
        survival = [float(rec["median_survival"]) for rec in mine]
        cap = int(mine[0]["cap"])
        name = NAMES.get(agent, agent)
        name = name if name.isupper() else name.lower()  # "PEB", "standard"
        parts.append(
            f"{name} median survival {np.median(survival):,.0f} "
            f"({sum(s >= cap for s in survival)} of {len(mine)} seeds reach {cap:,})"
        )
    return ", ".join(parts)


def _record(ctx: Context, spec: RunSpec, notes: list[str]) -> dict[str, Any]:
    """The campaign's evaluation of the run, or one made now (shorter: the note says so)."""
    from tl_core.campaign.measures import targets

    stored = ctx.evaluation(spec)
    if stored is not None:
        return stored
    policy, config = ctx.policy(spec), spec.config
    if config["metric"] == "targets":
        return targets(policy, config)
    notes.append(
        f"{spec.preset}: survival measured now, up to {QUICK_EVALUATION_LIMIT:,} steps, not "
        f"{DEFAULT_CAP:,} (the campaign measures those)"
    )
    return survival_record(
        policy, config["env_id"], float(config["gamma"]), cap=QUICK_EVALUATION_LIMIT, episodes=1
    )


def _claims(
    key: tuple[str, int], records: dict[str, list[dict[str, Any]]], seeds: list[int]
) -> list[ClaimResult]:
    preset, limit = key
    peb, standard = records["peb"], records["standard"]
    if "mean_targets" in peb[0]:
        found = compare([r["mean_targets"] for r in peb], [r["mean_targets"] for r in standard])
        return [
            ClaimResult(
                "Fig. 6",
                "on the Infinite Cube Pusher our agent drastically outperforms the standard PPO",
                f"per seed, targets reached in {peb[0]['time_limit']}-step episodes (trained on "
                f"{limit}): PEB minus standard; holds when over 0 by 2 s.e.",
                f"targets: PEB {found.mean_a:.1f} ± {found.se_a:.1f}, standard "
                f"{found.mean_b:.1f} ± {found.se_b:.1f}",
                found.verdict,
                seeds,
                {
                    "PEB targets": [r["mean_targets"] for r in peb],
                    "standard targets": [r["mean_targets"] for r in standard],
                },
                found.difference,
                found.se,
            )
        ]
    cap = int(peb[0]["cap"])
    survival = {a: [float(r["median_survival"]) for r in records[a]] for a in records}
    discounted = {a: [float(r["mean_discounted_return"]) for r in records[a]] for a in records}
    better = compare(discounted["peb"], discounted["standard"])
    per_seed = {
        "PEB discounted return": discounted["peb"],
        "standard discounted return": discounted["standard"],
        "PEB survival": survival["peb"],
        "standard survival": survival["standard"],
    }
    claims = [
        ClaimResult(
            "Fig. 6",
            f"{preset} (T={limit}): partial-episode bootstrapping allows our agent to "
            "significantly outperform the standard PPO",
            "per seed, the discounted return of evaluation episodes of up to "
            f"{cap:,} steps: PEB minus standard; holds when over 0 by 2 s.e.",
            _survival_result(
                better, ("PEB", "standard"), survival["peb"], survival["standard"], cap
            ),
            better.verdict,
            seeds,
            per_seed,
            better.difference,
            better.se,
        )
    ]
    if preset == "hopper-peb" and limit == HOPS_WHEN_TRAINED_AT:
        hopping = [s >= cap for s in survival["peb"]]
        share = float(np.mean(hopping))
        if cap < DEFAULT_CAP:
            verdict = "inconclusive"  # measured on shorter episodes than the claim's
        elif share >= SEEDS_THAT_HOP:
            verdict = "holds"
        elif share <= 1 - SEEDS_THAT_HOP:
            verdict = "fails"
        else:
            verdict = "inconclusive"
        claims.append(
            ClaimResult(
                "Fig. 6",
                f"T={limit}: even if trained with episodes of only {limit} steps, the agent "
                "with PEB manages to learn to hop for at least 10^6 time steps",
                f"per seed, the median survival of {len(peb[0]['survival'])} episodes capped at "
                f"{cap:,} steps; holds when {SEEDS_THAT_HOP:.0%} of the PEB seeds reach the cap, "
                f"fails when {1 - SEEDS_THAT_HOP:.0%} or fewer do",
                f"{sum(hopping)} of {len(hopping)} PEB seeds hop {cap:,} steps",
                verdict,
                seeds,
                {"PEB survival": survival["peb"]},
                float(np.mean(survival["peb"])),
                float(np.std(survival["peb"], ddof=1) / np.sqrt(len(hopping)))
                if len(hopping) > 1
                else None,
            )
        )
    return claims


def _survival_result(
    found: Comparison,
    labels: tuple[str, str],
    survival_a: list[float],
    survival_b: list[float],
    cap: int,
) -> str:
    """The result of a PEB-against-standard claim: `found` compares the two groups'
    discounted returns (`compare`), the survivals are each seed's median."""
    a, b = labels
    return (
        f"discounted return: {a} {found.mean_a:.1f} ± {found.se_a:.1f}, {b} {found.mean_b:.1f} "
        f"± {found.se_b:.1f}; median survival: {a} {np.median(survival_a):,.0f}, {b} "
        f"{np.median(survival_b):,.0f} of {cap:,} steps; seeds reaching {cap:,}: {a} "
        f"{_reaching(survival_a, cap)}, {b} {_reaching(survival_b, cap)}"
    )


def _reaching(survival: list[float], cap: int) -> str:
    return f"{sum(s >= cap for s in survival)} of {len(survival)}"

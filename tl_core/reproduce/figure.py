"""What every figure of `tl reproduce` is and shares.

A figure follows the `Figure` protocol: `needs(ctx)` lists the runs (RunSpecs) and
`build(ctx, specs)` draws plotly figures from the finished runs and returns the paper's claims
beside what was measured, each with a verdict (`ClaimResult`, `FigureResult`). `Context` holds
what the figures share: the run manager, the mode and the seeds. `--quick` uses fewer seeds and
shorter evaluations (the report says so); the default settings are the paper's (seeds 0, 1000,
..., 9000), meant for a cluster. The helpers here read finished runs; `plotting` draws them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from tl_core.analysis.seeds import aggregate_curves
from tl_core.campaign.results import CampaignResults, CampaignRun
from tl_core.presets import get_preset, resolve
from tl_core.runs.spec import RunSpec, specs_for
from tl_core.time_limits import Switches

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from tl_core.agents.policy import NumpyActorCritic


VERDICTS = ("holds", "fails", "inconclusive")


@dataclass
class ClaimResult:
    """One of the paper's claims beside what was measured, with a verdict that can fail.

    `measure` is how the claim is judged, fixed in the code before the numbers are in;
    `per_seed` has one number per seed (of `seeds`) for each quantity compared (e.g. "ta",
    "standard"); `mean` ± `se` is the compared quantity over seeds (e.g. TA minus standard).
    A claim checked against an exact solution is `analytic`.
    """

    figure: str  # the paper's figure or section, e.g. "Fig. 5"
    claim: str  # the paper's words
    measure: str  # how it is judged
    measured: str  # what we measured, in a sentence
    verdict: str  # one of VERDICTS
    seeds: list[int] = field(default_factory=list)
    per_seed: dict[str, list[float]] = field(default_factory=dict)
    mean: float | None = None
    se: float | None = None
    analytic: bool = False

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")
        for name, values in self.per_seed.items():
            if len(values) != len(self.seeds):
                raise ValueError(f"{name}: {len(values)} values for {len(self.seeds)} seeds")

    @property
    def holds(self) -> bool:
        return self.verdict == "holds"

    def as_json(self) -> dict[str, Any]:
        return {
            "figure": self.figure,
            "claim": self.claim,
            "measure": self.measure,
            "measured": self.measured,
            "seeds": list(self.seeds),
            "per_seed": {name: [float(v) for v in vs] for name, vs in self.per_seed.items()},
            "mean": None if self.mean is None else float(self.mean),
            "se": None if self.se is None else float(self.se),
            "verdict": self.verdict,
            "analytic": self.analytic,
        }


def verdict_of(holds: bool) -> str:
    """The verdict of a claim judged by a test that can only pass or fail (exact checks)."""
    return "holds" if holds else "fails"


@dataclass
class FigureResult:
    name: str
    title: str
    paper: str  # which figure or section of the paper
    settings: str
    claims: list[ClaimResult] = field(default_factory=list)
    figures: list[go.Figure] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class Context:
    """What the figures share: the run manager, the mode, the seeds asked for, and the
    campaign's committed results (`campaign`), which serve a run before the store does."""

    manager: Any
    quick: bool
    seeds: list[int] | None = None
    run_ids: dict[str, str] = field(default_factory=dict)  # run key -> run id
    campaign: CampaignResults | None = None
    train_ppo: bool = True  # False: PPO runs come from the campaign only, none is trained

    def has(self, spec: RunSpec) -> bool:
        """Whether the run's numbers are at hand (committed or finished in the store)."""
        return (self.campaign is not None and spec.key in self.campaign) or (
            spec.key in self.run_ids
        )

    def committed(self, spec: RunSpec) -> CampaignRun | None:
        return None if self.campaign is None else self.campaign.get(spec.key)

    def seeds_for(self, preset: str, quick_count: int) -> list[int]:
        if self.seeds is not None:
            return list(self.seeds)
        defaults = list(get_preset(preset).seeds)
        return defaults[:quick_count] if self.quick else defaults

    def specs(
        self,
        preset: str,
        agents: list[str],
        seeds: list[int],
        overrides: list[str] | tuple[str, ...] = (),
    ) -> list[RunSpec]:
        config, _ = resolve(get_preset(preset), list(overrides))
        kind = get_preset(preset).kind
        return [
            spec
            for agent in agents
            for spec in specs_for(preset, kind, config, Switches.parse(agent), seeds)
        ]

    def metrics(self, spec: RunSpec) -> dict[str, Any]:
        committed = self.committed(spec)
        if committed is not None:
            return committed.metrics
        return self.manager.get(self.run_ids[spec.key])["metrics"]

    def curve(self, spec: RunSpec) -> list[dict[str, Any]]:
        committed = self.committed(spec)
        if committed is not None:
            return committed.curve
        return self.manager.curve(self.run_ids[spec.key])

    def evaluation(self, spec: RunSpec) -> dict[str, Any] | None:
        """The campaign's evaluation record of the run (its claim's measure), if it has one."""
        committed = self.committed(spec)
        return None if committed is None else committed.evaluation

    def arrays(self, spec: RunSpec) -> dict[str, np.ndarray]:
        committed = self.committed(spec)
        if committed is not None and spec.kind == "tabular":
            return {"q": committed.table()}
        _, arrays = self.manager.latest_snapshot(self.run_ids[spec.key])
        return arrays

    def policy(self, spec: RunSpec) -> NumpyActorCritic:
        from tl_core.agents.policy import NumpyActorCritic

        committed = self.committed(spec)
        if committed is not None:
            return committed.policy()
        return NumpyActorCritic.from_arrays(self.arrays(spec))

    def campaign_specs(self, experiment: str, variant: str | None = None) -> list[RunSpec]:
        """The runs of a campaign experiment (one variant, or all), with today's keys."""
        from tl_core.campaign.experiments import BY_NAME
        from tl_core.campaign.runner import variant_specs

        chosen = BY_NAME[experiment]
        return [
            spec
            for v in chosen.variants
            if variant is None or v.name == variant
            for spec in variant_specs(chosen, v)
            if self.seeds is None or spec.seed in self.seeds
        ]


class Figure(Protocol):
    """One of the paper's figures: the runs it needs, then what it draws and claims."""

    name: str  # its name on the command line and its anchor in the report
    title: str
    paper: str  # which figure or section of the paper

    def needs(self, ctx: Context) -> list[RunSpec]: ...

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult: ...


def by_agent(specs: list[RunSpec]) -> dict[str, list[RunSpec]]:
    """The runs grouped by agent, in the order the agents first appear."""
    out: dict[str, list[RunSpec]] = {}
    for spec in specs:
        out.setdefault(spec.agent, []).append(spec)
    return out


def mean_curve(
    ctx: Context, specs: list[RunSpec], key: str = "return"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps, mean and standard error over the runs' curves (`tl_core.analysis.seeds`)."""
    aggregate = aggregate_curves([ctx.curve(spec) for spec in specs], key)
    return aggregate.steps, aggregate.mean, aggregate.stderr


def env_model(env_id: str) -> Any:
    """The exact model (transitions, rewards, terminal states) of one of the tabular envs."""
    from tl_core.envs.factory import tabular_model

    return tabular_model(env_id)

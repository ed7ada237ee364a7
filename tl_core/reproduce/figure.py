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
from tl_core.presets import get_preset, resolve
from tl_core.runs.spec import RunSpec, specs_for
from tl_core.time_limits import Switches

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from tl_core.agents.policy import NumpyActorCritic


@dataclass
class ClaimResult:
    claim: str  # the paper's words
    measured: str  # what we measured
    holds: bool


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
    """What the figures share: the run manager, the mode, the seeds asked for."""

    manager: Any
    quick: bool
    seeds: list[int] | None = None
    run_ids: dict[str, str] = field(default_factory=dict)  # run key -> run id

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

    def run(self, spec: RunSpec) -> dict[str, Any]:
        run_id = self.run_ids[spec.key]
        return self.manager.get(run_id)

    def curve(self, spec: RunSpec) -> list[dict[str, Any]]:
        return self.manager.curve(self.run_ids[spec.key])

    def arrays(self, spec: RunSpec) -> dict[str, np.ndarray]:
        _, arrays = self.manager.latest_snapshot(self.run_ids[spec.key])
        return arrays

    def policy(self, spec: RunSpec) -> NumpyActorCritic:
        from tl_core.agents.policy import NumpyActorCritic

        return NumpyActorCritic.from_arrays(self.arrays(spec))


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

"""The demo agents: which of a campaign variant's seeds the dashboard and the lessons play.

The rule, stated before any result: rank the variant's seeds of one agent by the measure its
claim is judged by (`RANKED_BY`; the final evaluation return where no evaluation is stored),
and play the seed nearest the seeds' median (the lower seed on a tie). A demo is then a
typical run, neither the best nor the worst, and says where it stands among the others.
`import_demos` makes each picked policy a finished run of a store under its campaign key,
so a view asking for that run plays it at once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tl_core.campaign.results import CampaignResults, CampaignRun

Measure = Callable[[CampaignRun], float]

RANKED_BY: dict[str, tuple[str, Measure]] = {
    "photo-finish": ("median end step", lambda run: run.evaluation["median_end_step"]),
    "survival": ("median survival", lambda run: run.evaluation["median_survival"]),
    "targets": ("targets reached", lambda run: run.evaluation["mean_targets"]),
}
FINAL_RETURN: tuple[str, Measure] = ("final evaluation return", lambda run: run.metrics["return"])


@dataclass(frozen=True)
class Demo:
    experiment: str
    variant: str
    agent: str
    seed: int
    run_key: str
    policy: Path
    measure: str  # what the seeds are ranked by
    value: float
    median: float
    rank: int  # 1: the highest value among the seeds
    seeds: int

    def describe(self) -> str:
        return (
            f"seed {self.seed}, the typical one of {self.seeds}: its {self.measure} "
            f"({self.value:g}) is the nearest to the seeds' median ({self.median:g}); "
            f"{_ordinal(self.rank)} highest"
        )


def pick(results: CampaignResults, experiment: str, variant: str, agent: str) -> Demo | None:
    """The demo of one agent of a written variant, or None when the variant is not written
    or ships no policies."""
    from tl_core.campaign.experiments import BY_NAME

    runs = sorted(
        (
            run
            for run in results.runs.values()
            if (run.experiment, run.variant, run.agent) == (experiment, variant, agent)
            and "policy" in run.entry
        ),
        key=lambda run: run.seed,
    )
    if not runs:
        return None
    chosen = BY_NAME[experiment].measure if experiment in BY_NAME else None
    name, measure = RANKED_BY[chosen] if chosen and runs[0].evaluation else FINAL_RETURN
    values = np.array([float(measure(run)) for run in runs])
    median = float(np.median(values))
    index = int(np.argmin(np.abs(values - median)))  # the first (lowest seed) on a tie
    run = runs[index]
    return Demo(
        experiment,
        variant,
        agent,
        run.seed,
        str(run.entry["run_key"]),
        run.folder / run.entry["policy"],
        name,
        float(values[index]),
        median,
        int(np.sum(values > values[index])) + 1,
        len(runs),
    )


def import_demos(store, demos: Sequence[Demo], results: CampaignResults) -> list[str]:
    """Each demo's policy as a finished run of `store` with its campaign key (its curve and
    metrics with it); skips what the store already has. Returns the keys imported."""
    from tl_core.checkpoints import load_checkpoint
    from tl_core.runs.spec import RunSpec

    imported = []
    for demo in demos:
        if store.find_reusable(demo.run_key) is not None:
            continue
        run = results.get(demo.run_key)
        checkpoint = load_checkpoint(demo.policy)
        preset = _preset_of(demo.experiment)
        spec = RunSpec(preset, "ppo", demo.agent, demo.seed, checkpoint["config"])
        if spec.key != demo.run_key:
            continue  # made by other code: its key is no longer the one views ask for
        steps = int(run.metrics["steps"])
        with store.atomically():
            run_id = store.create_run(spec, "campaign", spec.config.get("steps"))
            for point in run.curve:
                store.add_curve_point(run_id, point["step"], point)
            store.add_snapshot(run_id, steps, checkpoint["policy"].arrays())
            store.add_checkpoint(run_id, steps, str(demo.policy), keep=1)
            store.finish(run_id, "done", metrics=run.metrics)
        imported.append(demo.run_key)
    return imported


def _preset_of(experiment: str) -> str:
    from tl_core.campaign.experiments import BY_NAME

    return BY_NAME[experiment].preset


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


__all__ = ["Demo", "import_demos", "pick"]

"""Run what the chosen figures need, all at once, then draw them and write the report."""

from __future__ import annotations

import functools
import logging
import traceback
from collections.abc import Sequence
from pathlib import Path

from tl_core.reproduce.figure import Context, Figure, FigureResult
from tl_core.reproduce.figures import FIGURES
from tl_core.reproduce.report import write_report

log = logging.getLogger(__name__)


def reproduce(
    names: Sequence[str],
    manager,
    quick: bool,
    seeds: list[int] | None,
    out: Path,
    command: str,
    show_progress: bool = True,
    train: bool = False,
) -> tuple[Path, list[FigureResult]]:
    """Without `quick` or `train`, the PPO figures come from the campaign's committed results
    (`static/campaign/`) and the store's finished runs, and only tabular runs (seconds each,
    where not committed) are trained; `train`
    trains the missing PPO runs too (the paper's settings: a cluster's work), `quick` trains
    short versions of everything."""
    from tl_core.campaign.results import CampaignResults
    from tl_core.runs.progress import ProgressDisplay
    from tl_core.shipped import code_version, import_into

    import_into(manager.store)  # the shipped checkpoints are finished runs too
    figures = [FIGURES[name]() for name in names]
    campaign = None if quick else CampaignResults()
    ctx = Context(manager, quick, seeds, campaign=campaign, train_ppo=quick or train)
    needs = {figure.name: figure.needs(ctx) for figure in figures}
    unique = {
        spec.key: spec
        for specs in needs.values()
        for spec in specs
        if not ctx.has(spec)
        and (ctx.train_ppo or spec.kind != "ppo" or _finished(manager.store, spec.key))
    }
    submissions = manager.submit(list(unique.values()))
    ctx.run_ids = {key: s.run_id for key, s in zip(unique, submissions, strict=True)}
    labels = {
        s.run_id: f"{spec.preset} {spec.agent} seed {spec.seed}"
        for s, spec in zip(submissions, unique.values(), strict=True)
    }
    display = ProgressDisplay(manager, labels) if show_progress and labels else None
    try:
        statuses = manager.wait(list(labels))
    finally:
        if display is not None:
            display.close()
    results = []
    for figure in figures:
        failed = [
            spec
            for spec in needs[figure.name]
            if spec.key in ctx.run_ids and statuses.get(ctx.run_ids[spec.key], "done") != "done"
        ]
        if failed:
            errors = {manager.get(ctx.run_ids[s.key])["error"] for s in failed}
            why = f"{len(failed)} runs did not finish: " + "; ".join(sorted(map(str, errors)))
            results.append(_not_reproduced(figure, [why]))
            continue
        available = [spec for spec in needs[figure.name] if ctx.has(spec)]
        missing = _missing(needs[figure.name], available)
        if not available:
            results.append(_not_reproduced(figure, missing))
            continue
        try:
            result = figure.build(ctx, available)
            result.notes += missing
            results.append(result)
        except Exception as error:
            log.exception("cannot draw %s", figure.name)
            why = [f"{type(error).__name__}: {error}", traceback.format_exc(limit=3)]
            results.append(_not_reproduced(figure, why))
    settings = {
        "command": command,
        "quick": quick,
        "campaign": None if campaign is None else str(campaign.folder),
        "store": manager.store.path,
        "code": code_version(),
    }
    return write_report(results, out, settings), results


def _finished(store, key: str) -> bool:
    """Whether the store has this run done (reused, not trained)."""
    run = store.find_reusable(key)
    return run is not None and run["status"] == "done"


def _missing(needed: list, available: list) -> list[str]:
    """One note naming the runs not at hand yet, by campaign variant, and the command that
    makes them."""
    have = {spec.key for spec in available}
    where = _campaign_variants()
    variants: dict[str, int] = {}
    for spec in needed:
        if spec.key not in have:
            name = where.get(spec.key, spec.preset)
            variants[name] = variants.get(name, 0) + 1
    if not variants:
        return []
    experiments = sorted({name.split("/")[0] for name in variants if "/" in name})
    how = f"tl campaign run {' '.join(experiments)}, or " if experiments else ""
    return [
        f"not measured yet: {sum(variants.values())} runs of "
        f"{', '.join(variants)} ({how}tl reproduce --train)"
    ]


@functools.cache
def _campaign_variants() -> dict[str, str]:
    """Run key -> "experiment/variant" of every campaign run."""
    from tl_core.campaign.experiments import EXPERIMENTS
    from tl_core.campaign.runner import variant_specs

    return {
        spec.key: f"{experiment.name}/{variant.name}"
        for experiment in EXPERIMENTS
        for variant in experiment.variants
        for spec in variant_specs(experiment, variant)
    }


def _not_reproduced(figure: Figure, notes: list[str]) -> FigureResult:
    """A figure that could not be drawn, and why."""
    return FigureResult(figure.name, figure.title, figure.paper, "not reproduced", notes=notes)

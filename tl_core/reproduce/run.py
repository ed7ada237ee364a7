"""Run what the chosen figures need, all at once, then draw them and write the report."""

from __future__ import annotations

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
) -> tuple[Path, list[FigureResult]]:
    from tl_core.runs.progress import ProgressDisplay
    from tl_core.shipped import code_version, import_into

    import_into(manager.store)  # the shipped checkpoints are finished runs too
    figures = [FIGURES[name]() for name in names]
    ctx = Context(manager, quick, seeds)
    needs = {figure.name: figure.needs(ctx) for figure in figures}
    unique = {spec.key: spec for specs in needs.values() for spec in specs}
    submissions = manager.submit(list(unique.values()))
    ctx.run_ids = {key: s.run_id for key, s in zip(unique, submissions, strict=True)}
    labels = {
        s.run_id: f"{spec.preset} {spec.agent} seed {spec.seed}"
        for s, spec in zip(submissions, unique.values(), strict=True)
    }
    display = ProgressDisplay(manager, labels) if show_progress else None
    try:
        statuses = manager.wait(list(labels))
    finally:
        if display is not None:
            display.close()
    results = []
    for figure in figures:
        missing = [spec for spec in needs[figure.name] if statuses[ctx.run_ids[spec.key]] != "done"]
        if missing:
            errors = {manager.get(ctx.run_ids[s.key])["error"] for s in missing}
            why = f"{len(missing)} runs did not finish: " + "; ".join(sorted(map(str, errors)))
            results.append(_not_reproduced(figure, [why]))
            continue
        try:
            results.append(figure.build(ctx, needs[figure.name]))
        except Exception as error:
            log.exception("cannot draw %s", figure.name)
            why = [f"{type(error).__name__}: {error}", traceback.format_exc(limit=3)]
            results.append(_not_reproduced(figure, why))
    settings = {
        "command": command,
        "quick": quick,
        "store": manager.store.path,
        "code": code_version(),
    }
    return write_report(results, out, settings), results


def _not_reproduced(figure: Figure, notes: list[str]) -> FigureResult:
    """A figure that could not be drawn, and why."""
    return FigureResult(figure.name, figure.title, figure.paper, "not reproduced", notes=notes)

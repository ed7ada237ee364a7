"""Carry an unfinished campaign to another machine or checkout.

`pack` copies, for every run of a variant not yet written, what the run store holds of it: a
finished run's final checkpoint, metrics and curve; an unfinished run's checkpoint and its
curve up to that step. The runs of one agent are packed at the step they all kept (as
`runner.resume_groups` resumes them), so they go on as one seed group. The folder
(`static/campaign-progress/` by default, next to `static/campaign/`; the wheel leaves it out)
can be committed or copied:

    <folder>/<experiment>/<variant>/progress.json    what each run has done so far
    <folder>/<experiment>/<variant>/<agent>-seed<seed>.pt

`unpack` puts them into a run store: finished runs as done, the others as interrupted runs
with their checkpoint, which `tl campaign run` then resumes from that step. A run that the
store already holds as far (or further) is left alone, as is an entry whose run key today's
code no longer gives (other code or settings: it is trained again). A resumed run starts new
episodes at the step it goes on from; the variant's JSON names those steps (`resumed_at`).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tl_core.campaign.runner import VariantState, load_result, resume_groups, write_atomically

PROGRESS_FORMAT = "tl-campaign-progress-1"
UNPACKED_ERROR = "interrupted: carried over from {folder} at step {step:,}"


class ProgressError(RuntimeError):
    """A progress folder that cannot be read: the message names the file."""


@dataclass(frozen=True)
class Packed:
    """What a folder holds of one variant."""

    label: str
    runs: int
    finished: int
    steps: int  # steps done, over its runs


def default_folder(out: Path) -> Path:
    return out.parent / "campaign-progress"


def progress_path(folder: Path, item: VariantState) -> Path:
    return folder / item.experiment.name / item.variant.name / "progress.json"


def pack(store, items: Sequence[VariantState], folder: Path) -> list[Packed]:
    """Write the progress of every variant of `items` that is not written yet, and drop what
    the folder holds of the written ones. A run the folder holds further than the store (a
    store that has not taken the folder up) keeps its packed entry. Returns what was packed."""
    packed = []
    for item in items:
        variant_dir = progress_path(folder, item).parent
        if item.state not in ("missing", "stale"):
            shutil.rmtree(variant_dir, ignore_errors=True)
            continue
        for attempt in range(3):  # a running group may drop a checkpoint while it is copied
            try:
                entries = _pack_variant(store, item, variant_dir)
                break
            except FileNotFoundError:
                if attempt == 2:
                    raise
        if not entries:
            continue
        write_atomically(
            progress_path(folder, item),
            json.dumps(
                {
                    "format": PROGRESS_FORMAT,
                    "experiment": item.experiment.name,
                    "variant": item.variant.name,
                    "packed": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                    "runs": entries,
                },
                indent=1,
                allow_nan=False,
            )
            + "\n",
        )
        keep = {"progress.json", *(entry["checkpoint"] for entry in entries)}
        for path in variant_dir.iterdir():
            if path.name not in keep:
                path.unlink()
        packed.append(_summary(item, entries))
    return packed


def _pack_variant(store, item: VariantState, variant_dir: Path) -> list[dict[str, Any]]:
    """The variant's entries: the store's runs, copied in, where they are ahead of what the
    folder holds."""
    previous = _read(variant_dir / "progress.json") or {"runs": []}
    keys = {spec.key for spec in item.specs}
    chosen = {e["run_key"]: (e, None) for e in previous["runs"] if e["run_key"] in keys}
    for entry, source in _store_entries(store, item):
        old = chosen.get(entry["run_key"], (None, None))[0]
        if old is None or _ahead(entry, old):
            chosen[entry["run_key"]] = (entry, source)
    for entry, source in chosen.values():
        if source is not None:
            variant_dir.mkdir(parents=True, exist_ok=True)
            temporary = variant_dir / (entry["checkpoint"] + ".tmp")
            shutil.copyfile(source, temporary)
            os.replace(temporary, variant_dir / entry["checkpoint"])
    return sorted((e for e, _ in chosen.values()), key=lambda e: (e["agent"], e["seed"]))


def _ahead(entry: dict[str, Any], other: dict[str, Any]) -> bool:
    if (entry["status"] == "done") != (other["status"] == "done"):
        return entry["status"] == "done"
    return int(entry["step"]) >= int(other["step"])


def _store_entries(store, item: VariantState) -> list[tuple[dict[str, Any], str]]:
    """(entry, checkpoint file) for each PPO run of the variant the store holds: finished
    runs with their final checkpoint, the others at the step their agent's runs all kept."""
    found = []
    latest: dict[str, dict[str, int]] = {}  # agent -> run id -> its newest kept step
    specs_of: dict[str, Any] = {}
    for spec in item.specs:
        if spec.kind != "ppo":
            continue  # tabular runs take seconds: trained again
        done = next((r for r in store.with_key(spec.key) if r["status"] == "done"), None)
        if done is not None and done["checkpoint"]:
            entry = _entry(store, done, spec, int(done["step"]), whole=True)
            found.append(
                (entry | {"status": "done", "metrics": done["metrics"]}, done["checkpoint"])
            )
            continue
        furthest = _furthest(store, spec)
        if furthest is not None:
            run_id, step = furthest
            latest.setdefault(spec.agent, {})[run_id] = step
            specs_of[run_id] = spec
    for _, run_ids, step, common in resume_groups(store, latest):
        for run_id in run_ids:
            spec = specs_of[run_id]
            at = step if common else latest[spec.agent][run_id]
            entry = _entry(store, store.get(run_id), spec, at)
            found.append((entry | {"status": "unfinished"}, store.checkpoints(run_id)[at]))
    return found


def _furthest(store, spec) -> tuple[str, int] | None:
    """The run of this key, unfinished and of today's code, whose kept checkpoint got
    furthest (the newest of those)."""
    best = None
    for run in store.with_key(spec.key):
        if run["status"] not in ("queued", "running", "failed") or run["version"] != spec.version:
            continue
        kept = store.checkpoints(run["id"])
        if kept:
            candidate = (max(kept), run["created"], run["id"])
            best = max(best, candidate) if best else candidate
    return (best[2], best[0]) if best else None


def _entry(store, run, spec, step: int, whole: bool = False) -> dict[str, Any]:
    """What the folder says of a run at `step` (with its whole curve if `whole`)."""
    curve = store.curve(run["id"])
    return {
        "agent": spec.agent,
        "seed": spec.seed,
        "run_key": spec.key,
        "step": step,
        "checkpoint": f"{spec.agent.replace('+', '-')}-seed{spec.seed}.pt",
        "curve": curve if whole else [point for point in curve if point["step"] <= step],
        "resumed_at": store.resumes(run["id"]),
    }


def unpack(store, items: Sequence[VariantState], folder: Path) -> list[str]:
    """Put the folder's runs of the unwritten variants of `items` into the store. Returns
    one line per variant that gained runs (or had entries today's code no longer gives)."""
    from tl_core.runs.store import this_process

    said = []
    for item, progress in _unwritten_progress(items, folder):
        specs = {spec.key: spec for spec in item.specs}
        added = unknown = 0
        for entry in progress["runs"]:
            spec = specs.get(entry["run_key"])
            if spec is None:
                unknown += 1
                continue
            if not _store_is_behind(store, spec, int(entry["step"]), entry["status"]):
                continue
            source = progress_path(folder, item).parent / entry["checkpoint"]
            run_id = store.create_run(spec, this_process(), spec.config.get("steps"))
            target = store.checkpoint_dir(run_id) / f"step{int(entry['step'])}.pt"
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
            with store.atomically():
                for point in entry["curve"]:
                    store.add_curve_point(run_id, int(point["step"]), point)
                for step in entry.get("resumed_at", []):
                    store.add_resume(run_id, step)
                store.add_checkpoint(run_id, int(entry["step"]), str(target))
                if entry["status"] == "done":
                    store.finish(run_id, "done", metrics=entry["metrics"])
                else:
                    error = UNPACKED_ERROR.format(folder=folder, step=int(entry["step"]))
                    store.fail_if_active(run_id, error)
            added += 1
        if added or unknown:
            line = f"{item.experiment.name}/{item.variant.name}: {added} runs carried over"
            if unknown:
                line += f"; {unknown} left out (other code or settings: trained again)"
            said.append(line)
    return said


def _store_is_behind(store, spec, step: int, status: str) -> bool:
    runs = store.with_key(spec.key)
    if any(run["status"] == "done" for run in runs):
        return False
    if status == "done":
        return True
    furthest = _furthest(store, spec)
    return furthest is None or furthest[1] < step


def packed(items: Sequence[VariantState], folder: Path) -> dict[str, Packed]:
    """What the folder holds of each unwritten variant of `items`, by label."""
    found = {}
    for item, progress in _unwritten_progress(items, folder):
        keys = {spec.key for spec in item.specs}
        entries = [entry for entry in progress["runs"] if entry["run_key"] in keys]
        if entries:
            summary = _summary(item, entries)
            found[summary.label] = summary
    return found


def _unwritten_progress(items: Sequence[VariantState], folder: Path):
    """(variant, what the folder holds of it) for each unwritten variant it holds."""
    for item in items:
        if item.state in ("missing", "stale"):
            progress = _read(progress_path(folder, item))
            if progress is not None:
                yield item, progress


def _summary(item: VariantState, entries: list[dict[str, Any]]) -> Packed:
    return Packed(
        f"{item.experiment.name}/{item.variant.name}",
        len(entries),
        sum(entry["status"] == "done" for entry in entries),
        sum(int(entry["step"]) for entry in entries),
    )


def _read(path: Path) -> dict[str, Any] | None:
    try:
        progress = load_result(path)
    except RuntimeError as error:
        raise ProgressError(str(error)) from None
    if progress is not None and (
        not isinstance(progress, dict) or progress.get("format") != PROGRESS_FORMAT
    ):
        raise ProgressError(f"{path} is not campaign progress ({PROGRESS_FORMAT})")
    return progress

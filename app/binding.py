"""The runs behind what a view shows: submitted or reused through the run manager, followed
as they train, their newest snapshots kept for the view to draw."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from tl_core.runs import RunManager, RunSpec
from tl_core.runs.store import FINAL_STATUSES


@dataclass
class BoundRun:
    label: str  # the variant the run belongs to ("Standard", "TA", ...)
    spec: RunSpec
    run_id: str
    reused: bool
    status: str = "queued"
    step: int = 0
    total_steps: int = 1
    snapshot_step: int = -1
    arrays: dict[str, Any] | None = None
    metrics: dict[str, Any] | None = None
    error: str | None = None
    curve: list[dict[str, Any]] = field(default_factory=list)


class RunBinding:
    """`bind(specs)` replaces what is followed; `on_change(kind)` is called (from the
    manager's thread) when something arrived: "snapshot", "progress", "curve" or "status"."""

    def __init__(self, manager: RunManager, on_change: Callable[[str], None]) -> None:
        self.manager = manager
        self.on_change = on_change
        self._lock = threading.RLock()
        self._runs: dict[str, BoundRun] = {}
        self._unsubscribe: list[Callable[[], None]] = []
        self._generation = 0

    def bind(
        self, specs_by_label: dict[str, list[RunSpec]], force: bool = False, start: bool = True
    ) -> list[BoundRun]:
        """Follow these runs: queued or reused when `start`, else only those already stored."""
        with self._lock:
            self._release()
            self._generation += 1
            generation = self._generation
        labelled = [(label, spec) for label, specs in specs_by_label.items() for spec in specs]
        if start:
            submissions = self.manager.submit([spec for _, spec in labelled], force=force)
            found = [(s.run_id, s.reused) for s in submissions]
        else:
            found = []
            for _, spec in labelled:
                run = self.manager.store.find_reusable(spec.key)
                found.append((run["id"], True) if run else (None, False))
        bound = []
        for (label, spec), (run_id, reused) in zip(labelled, found, strict=True):
            if run_id is None:
                continue
            run = BoundRun(label, spec, run_id, reused)
            self._load(run)
            bound.append(run)
        with self._lock:
            if generation != self._generation:
                return bound  # a newer bind came in meanwhile
            self._runs = {run.run_id: run for run in bound}
            for run in bound:
                self._unsubscribe.append(
                    self.manager.subscribe(
                        run.run_id, lambda event, g=generation: self._event(event, g)
                    )
                )
        self.on_change("status")
        if any(run.arrays is not None for run in bound):
            self.on_change("snapshot")
        return bound

    def _load(self, run: BoundRun) -> None:
        stored = self.manager.get(run.run_id)
        run.status, run.step = stored["status"], stored["step"]
        run.total_steps = stored["total_steps"] or 1
        run.metrics, run.error = stored["metrics"], stored["error"]
        latest = self.manager.latest_snapshot(run.run_id)
        if latest is not None:
            run.snapshot_step, run.arrays = latest
        run.curve = self.manager.curve(run.run_id)

    def _event(self, event: dict[str, Any], generation: int) -> None:
        with self._lock:
            if generation != self._generation:
                return
            run = self._runs.get(event["run_id"])
            if run is None:
                return
            kind = event["type"]
            if kind == "snapshot" and event.get("step", 0) >= run.snapshot_step:
                run.snapshot_step, run.arrays = event["step"], event["arrays"]
            elif kind == "progress":
                run.step = event["step"]
                run.total_steps = event.get("total_steps") or run.total_steps
                run.status = "running"
            elif kind == "curve":
                run.curve.append(event["point"])
            elif kind == "started":
                run.status = "running"
            elif kind in FINAL_STATUSES:
                run.status = kind
                run.metrics = event.get("metrics") or run.metrics
                run.error = event.get("error")
                if kind == "done":
                    run.step = run.total_steps
            else:
                return
        self.on_change("status" if kind in FINAL_STATUSES or kind == "started" else kind)

    def count_fresh(self, specs: Iterable[RunSpec]) -> int:
        """How many of these runs have no stored or running run to reuse: binding them with
        `start` starts them."""
        return sum(self.manager.store.find_reusable(spec.key) is None for spec in specs)

    # -- what the view reads --------------------------------------------------------------------

    def runs(self, label: str | None = None) -> list[BoundRun]:
        with self._lock:
            return [r for r in self._runs.values() if label is None or r.label == label]

    def progress(self) -> float:
        runs = self.runs()
        if not runs:
            return 0.0
        return sum(min(1.0, r.step / max(1, r.total_steps)) for r in runs) / len(runs)

    def status_text(self) -> str:
        runs = self.runs()
        if not runs:
            return "nothing stored for these settings yet"
        counts: dict[str, int] = {}
        for run in runs:
            counts[run.status] = counts.get(run.status, 0) + 1
        parts = [f"{n} {status}" for status, n in sorted(counts.items())]
        reused = sum(r.reused for r in runs)
        text = f"{len(runs)} runs: " + ", ".join(parts)
        if reused:
            text += f" ({reused} from the store)"
        failed = [r for r in runs if r.status == "failed"]
        if failed:
            text += f"; failed: {failed[0].error}"
        return text

    def all_done(self) -> bool:
        runs = self.runs()
        return bool(runs) and all(r.status == "done" for r in runs)

    def stop(self) -> int:
        """Cancel the runs this binding started itself and that are still going."""
        stopped = 0
        for run in self.runs():
            if not run.reused and run.status not in FINAL_STATUSES:
                with contextlib.suppress(RuntimeError):  # it ended meanwhile
                    stopped += bool(self.manager.cancel(run.run_id))
        return stopped

    def _release(self) -> None:
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        self._unsubscribe = []
        self._runs = {}

    def close(self) -> None:
        with self._lock:
            self._generation += 1
            self._release()

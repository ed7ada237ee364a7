"""The run manager: submit or reuse runs, follow them as they train, the store's one writer.

    manager = RunManager("runs.sqlite")
    [submission] = manager.submit(specs_for("two-goal-gridworld", "tabular", config, agent, [0]))
    manager.subscribe(submission.run_id, callback)   # events as the run trains
    manager.wait([submission.run_id])
    manager.latest_snapshot(submission.run_id)       # (step, arrays)

Runs whose key is already queued, running or done are reused, not retrained (`force=True`
retrains, keeping the old run). New runs that differ only by seed share a task: tabular ones
all in one, trained vectorised; PPO ones in seed groups of at most `group_size` runs (default
`DEFAULT_GROUP_SIZE`), chunked in the order submitted and trained batched in one process.
Each run keeps its own row, reusable by its key, and cancelling one run of a PPO group stops
only that run. A run being trained by another process (a `tl train` beside a `tl serve`) is
followed through the store. Events are dicts with `type` (started, progress, curve,
snapshot, checkpoint, done, failed, cancelled), `run_id` and the report's fields.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
import uuid
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from tl_core.runs.spec import ALGORITHM_VERSIONS, RunSpec
from tl_core.runs.store import FINAL_STATUSES, RunStore, owner_is_alive, this_process

Callback = Callable[[dict[str, Any]], None]
log = logging.getLogger(__name__)
INTERRUPTED_BY_CLOSE = "interrupted: the manager was closed"
WATCH_INTERVAL = 0.5
# PPO runs trained together in one process: ten seeds batched run several times faster per
# run than ten processes, and a group's numbers are each run's alone (tl_core.agents.ppo)
DEFAULT_GROUP_SIZE = 10


@dataclass(frozen=True)
class Submission:
    run_id: str
    reused: bool


class RunManagerError(RuntimeError):
    pass


def _checked_group_size(group_size: int | None) -> int:
    if not group_size:
        return DEFAULT_GROUP_SIZE
    if group_size < 1:
        raise RunManagerError(f"group_size must be at least 1, got {group_size}")
    return group_size


class RunManager:
    def __init__(
        self,
        store: RunStore | str | None = None,
        executor: str = "local",
        workers: int | None = None,
        ray_address: str | None = None,
        snapshot_retention: int = 10,
        group_size: int | None = None,
    ) -> None:
        self.group_size = _checked_group_size(group_size)
        self.store = store if isinstance(store, RunStore) else RunStore(store)
        self.owner = this_process()
        self.snapshot_retention = snapshot_retention
        self.store.fail_orphans()
        self._lock = threading.RLock()
        self._subscribers: dict[str, list[Callback]] = defaultdict(list)
        self._task_of_run: dict[str, str] = {}
        self._unwritable: dict[str, str] = {}  # runs failed because the store refused a write
        self._recorded: set[str] = set()  # those of them whose failure the store now holds
        self._tasks: dict[str, dict[str, Any]] = {}
        self._finished = threading.Condition(self._lock)
        if executor == "local":
            from tl_core.runs.executors import LocalExecutor

            self.executor = LocalExecutor(self._on_message, workers)
        elif executor == "ray":
            from tl_core.runs.executors import RayExecutor

            self.executor = RayExecutor(self._on_message, ray_address, workers)
        else:
            raise RunManagerError(f"unknown executor {executor!r}; use local or ray")
        self._watched: dict[str, tuple] = {}
        self._closing = threading.Event()
        self._watcher = threading.Thread(target=self._watch_foreign_runs, daemon=True)
        self._watcher.start()

    # -- submitting ------------------------------------------------------------------------------

    def submit(self, specs: Iterable[RunSpec], force: bool = False) -> list[Submission]:
        """Reuse or queue each run; returns one submission per spec, in order."""
        submissions: list[Submission] = []
        fresh: list[tuple[RunSpec, str]] = []
        with self._lock:
            self._record_unwritable()
            for spec in specs:
                existing = None if force else self.store.find_reusable(spec.key)
                if existing is not None:
                    submissions.append(Submission(existing["id"], True))
                    continue
                run_id = self.store.create_run(spec, self.owner, spec.config.get("steps"))
                submissions.append(Submission(run_id, False))
                fresh.append((spec, run_id))
            for task in self._tasks_for(fresh):
                self._start(task)
        return submissions

    def _record_unwritable(self) -> None:
        """Write down the failures the store refused when they happened, now that it may take
        them: otherwise the store would show those runs running, and offer them for reuse."""
        for run_id, error in list(self._unwritable.items()):
            if run_id in self._recorded:
                continue
            self.store.fail_if_active(run_id, error)  # still unwritable: the caller hears it
            self._recorded.add(run_id)

    def _tasks_for(self, fresh: list[tuple[RunSpec, str]]) -> list[dict[str, Any]]:
        """Runs that differ only by seed share tasks: a tabular config's all in one, a PPO
        config's in groups of at most `group_size`, in the order they came."""
        by_config: dict[tuple, list[tuple[RunSpec, str]]] = defaultdict(list)
        for spec, run_id in fresh:
            config = str(sorted(spec.config.items()))
            by_config[(spec.kind, spec.preset, spec.agent, config)].append((spec, run_id))
        tasks = []
        for (kind, *_), members in by_config.items():
            size = len(members) if kind == "tabular" else self.group_size
            for start in range(0, len(members), size):
                chunk = members[start : start + size]
                tasks.append(self._task(kind, chunk[0][0].config, chunk))
        return tasks

    def _task(self, kind: str, config: dict, members: list[tuple[RunSpec, str]]) -> dict:
        return {
            "task_id": uuid.uuid4().hex[:12],
            "kind": kind,
            "config": config,
            "runs": [self._task_run(kind, run_id, spec.seed) for spec, run_id in members],
        }

    def _task_run(self, kind: str, run_id: str, seed: int) -> dict[str, Any]:
        run: dict[str, Any] = {"run_id": run_id, "seed": seed}
        if kind == "ppo":
            run["checkpoint_dir"] = str(self.store.checkpoint_dir(run_id))
        return run

    def _start(self, task: dict[str, Any]) -> None:
        with self._lock:
            self._tasks[task["task_id"]] = task
            for run in task["runs"]:
                self._task_of_run[run["run_id"]] = task["task_id"]
        self.executor.submit(task)

    def resume(self, run_id: str) -> Submission:
        """Go on with a failed PPO run from its last checkpoint."""
        return self.resume_group([run_id])[0]

    def resume_group(self, run_ids: Sequence[str], step: int | None = None) -> list[Submission]:
        """Go on with failed PPO runs of one config from their last checkpoints, as one seed
        group: their checkpoints must be of the same step (a group trained together, and
        interrupted together, checkpoints together). The environments start new episodes.
        With `step`, each goes on from its kept checkpoint of that step instead (a group
        interrupted while its members' newest checkpoints were being written)."""
        from tl_core.checkpoints import load_checkpoint

        runs = [self._resumable(run_id) for run_id in run_ids]
        if not runs:
            return []
        if step is not None:
            for run in runs:
                kept = self.store.checkpoints(run["id"])
                if step not in kept:
                    raise RunManagerError(f"run {run['id']} has no checkpoint of step {step}")
                run["checkpoint"] = kept[step]
        states = {run["id"]: load_checkpoint(run["checkpoint"])["training_state"] for run in runs}
        steps = {int(state["steps"]) for state in states.values()}
        if len({json.dumps(run["config"], sort_keys=True) for run in runs}) > 1 or len(steps) > 1:
            raise RunManagerError(
                "runs resume together only with one config and checkpoints of one step"
            )
        (step,) = steps
        members = []
        for run in runs:
            member = self._task_run("ppo", run["id"], run["seed"])
            curve = [p for p in self.store.curve(run["id"]) if p["step"] <= step]
            member["resume"] = {"checkpoint": run["checkpoint"], "curve": curve}
            members.append(member)
        task = {
            "task_id": uuid.uuid4().hex[:12],
            "kind": "ppo",
            "config": runs[0]["config"],
            "runs": members,
        }
        for run in runs:
            self.store.requeue(run["id"], self.owner)
            self.store.add_resume(run["id"], step)
        self._start(task)
        return [Submission(run["id"], False) for run in runs]

    def _resumable(self, run_id: str) -> dict[str, Any]:
        run = self._require(run_id)
        if run["kind"] != "ppo":
            raise RunManagerError(f"run {run_id} is tabular: only PPO runs resume")
        if run["status"] != "failed":
            raise RunManagerError(f"run {run_id} is {run['status']}: only failed runs resume")
        if not run["checkpoint"]:
            raise RunManagerError(f"run {run_id} has no checkpoint to resume from")
        if run["version"] != ALGORITHM_VERSIONS["ppo"]:
            raise RunManagerError(
                f"run {run_id} was trained by {run['version']}, this code is "
                f"{ALGORITHM_VERSIONS['ppo']}: it cannot go on; train it again"
            )
        return run

    def cancel(self, run_id: str) -> bool:
        """Stop a queued or running run: alone if it is one of a PPO group still training
        others, else with its whole task (a tabular task's seeds train as one)."""
        run = self._require(run_id)
        if run["status"] in FINAL_STATUSES:
            return False
        with self._lock:
            task_id = self._task_of_run.get(run_id)
        if task_id is None:
            raise RunManagerError(f"run {run_id} belongs to another process; cancel it there")
        return self._stop(run_id, task_id)

    def _stop(self, run_id: str, task_id: str) -> bool:
        with self._lock:
            task = self._tasks.get(task_id)
            others = [r for r, t in self._task_of_run.items() if t == task_id and r != run_id]
        if task is not None and task["kind"] == "ppo" and others:
            return self.executor.cancel_run(task_id, run_id)
        return self.executor.cancel(task_id)

    # -- following -------------------------------------------------------------------------------

    def _on_message(self, message: dict[str, Any]) -> None:
        kind, run_id = message["type"], message["run_id"]
        store = self.store
        try:
            if kind == "started":
                store.mark_running(run_id, self.owner)
            elif kind == "progress":
                store.set_progress(run_id, message["step"])
            elif kind == "curve":
                store.add_curve_point(run_id, message["step"], message["point"])
            elif kind == "snapshot":
                store.add_snapshot(
                    run_id, message["step"], message["arrays"], self.snapshot_retention
                )
            elif kind == "checkpoint":
                store.add_checkpoint(run_id, message["step"], message["path"])
            elif kind == "done":
                store.finish(run_id, "done", metrics=message["metrics"])
            elif kind == "failed":
                store.finish(run_id, "failed", error=message["error"])
            elif kind == "cancelled" and self._closing.is_set():
                # the workers stop because this manager closes, not because of a request:
                # the run can go on from its checkpoint later (`resume`), as after a crash
                kind, message = "failed", {**message, "type": "failed"}
                store.finish(run_id, "failed", error=INTERRUPTED_BY_CLOSE)
            elif kind == "cancelled":
                store.finish(run_id, "cancelled", error="cancelled")
        except Exception as error:  # a store that cannot be written fails the run, loudly
            with self._lock:
                if run_id in self._unwritable:
                    return  # already failed and told; the worker's last reports go nowhere
                self._unwritable[run_id] = str(error)
                task_id = self._task_of_run.get(run_id)
            if task_id is not None and kind not in FINAL_STATUSES:
                # the worker would train it on for nothing; cancel it off this thread
                threading.Thread(target=self._stop, args=(run_id, task_id), daemon=True).start()
            message = {"type": "failed", "run_id": run_id, "error": str(error)}
            kind = "failed"
        if kind in FINAL_STATUSES:
            with self._lock:
                task_id = self._task_of_run.pop(run_id, None)
                if task_id is not None and task_id not in self._task_of_run.values():
                    self._tasks.pop(task_id, None)
                self._finished.notify_all()
        self._notify(run_id, message)

    def _notify(self, run_id: str, event: dict[str, Any]) -> None:
        with self._lock:
            callbacks = list(self._subscribers.get(run_id, ()))
        for callback in callbacks:
            try:
                callback(event)
            except Exception:  # a subscriber's bug must not stop the others, nor the run
                log.exception("a subscriber of run %s failed on a %s event", run_id, event["type"])

    def subscribe(self, run_id: str, callback: Callback) -> Callable[[], None]:
        """Call `callback(event)` for each event of the run from now on; returns `unsubscribe`.

        A run this manager does not train (another process does, or it already ended) is
        followed through the store: progress, the newest snapshot and the final status.
        """
        self._require(run_id)
        with self._lock:
            self._subscribers[run_id].append(callback)
            if run_id not in self._task_of_run:
                self._watched[run_id] = (None, None)

        def unsubscribe() -> None:
            with self._lock:
                if callback in self._subscribers.get(run_id, []):
                    self._subscribers[run_id].remove(callback)
                if not self._subscribers.get(run_id):
                    self._subscribers.pop(run_id, None)
                    self._watched.pop(run_id, None)

        return unsubscribe

    def events(self, run_id: str, timeout: float | None = None) -> Iterator[dict[str, Any]]:
        """The run's events as an iterator, ending with its final one (done, failed or
        cancelled), or when no event came for `timeout` seconds."""
        inbox: queue.Queue = queue.Queue()
        unsubscribe = self.subscribe(run_id, inbox.put)
        try:
            run = self._require(run_id)
            if run["status"] in FINAL_STATUSES:
                yield {
                    "type": run["status"],
                    "run_id": run_id,
                    "metrics": run["metrics"],
                    "error": run["error"],
                }
                return
            while True:
                try:
                    event = inbox.get(timeout=timeout)
                except queue.Empty:
                    return
                yield event
                if event["type"] in FINAL_STATUSES:
                    return
        finally:
            unsubscribe()

    def _watch_foreign_runs(self) -> None:
        """Follow runs trained elsewhere, and honour cancel requests made through the store."""
        while not self._closing.wait(WATCH_INTERVAL):
            try:
                for run_id in self.store.cancel_requests(self.owner):
                    self.cancel(run_id)
            except Exception:
                log.exception("cannot honour the store's cancel requests")
            with self._lock:
                watched = dict(self._watched)
            for run_id, (last_step, last_status) in watched.items():
                try:
                    run = self.store.get(run_id)
                except Exception:
                    continue
                if run is None:
                    continue
                if run["step"] != last_step:
                    self._notify(
                        run_id,
                        {
                            "type": "progress",
                            "run_id": run_id,
                            "step": run["step"],
                            "total_steps": run["total_steps"],
                        },
                    )
                    latest = self.store.latest_snapshot(run_id)
                    if latest is not None:
                        self._notify(
                            run_id,
                            {
                                "type": "snapshot",
                                "run_id": run_id,
                                "step": latest[0],
                                "arrays": latest[1],
                            },
                        )
                if run["status"] != last_status and run["status"] in FINAL_STATUSES:
                    self._notify(
                        run_id,
                        {
                            "type": run["status"],
                            "run_id": run_id,
                            "metrics": run["metrics"],
                            "error": run["error"],
                        },
                    )
                with self._lock:
                    if run_id in self._watched:
                        self._watched[run_id] = (run["step"], run["status"])

    def wait(self, run_ids: Iterable[str], timeout: float | None = None) -> dict[str, str]:
        """Block until every run has ended (or `timeout` seconds); their statuses."""
        run_ids = list(run_ids)
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            statuses = {
                run_id: "failed" if run_id in self._unwritable else self._require(run_id)["status"]
                for run_id in run_ids
            }
            pending = [r for r, s in statuses.items() if s not in FINAL_STATUSES]
            if not pending:
                return statuses
            for run_id in pending:  # a run of a process that died will never finish
                run = self.store.get(run_id)
                if run and run_id not in self._task_of_run and not owner_is_alive(run["owner"]):
                    self.store.fail_if_active(run_id, "interrupted: its process ended")
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                return statuses
            with self._lock:
                self._finished.wait(timeout=min(0.5, remaining) if remaining else 0.5)

    # -- reading ---------------------------------------------------------------------------------

    def _require(self, run_id: str) -> dict[str, Any]:
        run = self.store.get(run_id)
        if run is None:
            raise RunManagerError(f"no run {run_id!r} in {self.store.path}")
        return run

    def get(self, run_id: str) -> dict[str, Any]:
        return self._require(run_id)

    def runs(self, preset: str | None = None) -> list[dict[str, Any]]:
        return self.store.list(preset=preset)

    def latest_snapshot(self, run_id: str):
        return self.store.latest_snapshot(run_id)

    def curve(self, run_id: str) -> list[dict[str, Any]]:
        return self.store.curve(run_id)

    def active_runs(self) -> int:
        """Runs this manager has queued or training now."""
        with self._lock:
            return len(self._task_of_run)

    def close(self) -> None:
        """Stop the workers; runs still going are marked failed ("interrupted"), so a PPO
        run can be resumed from its last checkpoint later."""
        self._closing.set()
        self.executor.shutdown()
        with self._lock:
            open_runs = list(self._task_of_run)
        for run_id in open_runs:
            self.store.fail_if_active(run_id, INTERRUPTED_BY_CLOSE)
        self.store.close()

    def __enter__(self) -> RunManager:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

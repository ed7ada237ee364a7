"""Where tasks run: local worker processes, or Ray for users who outgrow one machine.

Both take tasks (`tl_core.runs.worker`) and hand every report to `on_message`, from a thread
of their own. A worker that dies (killed, out of memory) fails the runs it held, with the
reason, and the executor carries on with a fresh worker. `cancel(task_id)` stops a whole task;
`cancel_run(task_id, run_id)` stops one run of a PPO seed group, whose other runs go on.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import queue
import threading
from collections import deque
from collections.abc import Callable
from multiprocessing.connection import Connection, wait
from typing import Any

OnMessage = Callable[[dict[str, Any]], None]
WORKER_NICENESS = 10
FINAL = ("done", "failed", "cancelled")


def pin_to_core(core: int | None) -> None:
    """Keep this process, and the threads it starts from now on, on one CPU core.

    A seed group's process hands every environment step to EnvPool's worker thread and waits
    for it: on one core that hand-over costs a thread switch, across cores a wake-up of the
    other core, which made a group of 10 about a quarter slower on this project's machine.
    """
    if core is None or not hasattr(os, "sched_setaffinity"):
        return
    allowed = sorted(os.sched_getaffinity(0))
    with contextlib.suppress(OSError):
        os.sched_setaffinity(0, {allowed[core % len(allowed)]})


def worker_main(conn: Connection, core: int | None = None) -> None:
    """A local worker process: one task at a time, reports over its pipe.

    Workers run at a lower priority (nice +10): training takes what CPU is left after the
    process that serves browsers, so a dashboard stays smooth while it trains. Each worker
    keeps to its own core (`pin_to_core`).
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with contextlib.suppress(OSError):
        os.nice(WORKER_NICENESS)
    pin_to_core(core)
    from tl_core.runs.worker import execute_task

    controls = _Controls(conn)
    while not controls.stopping:
        try:
            message = conn.recv()
        except (EOFError, KeyboardInterrupt):
            return
        if message is None:
            return
        if message[0] != "task":  # a cancel that came after its task ended
            continue
        task = message[1]
        controls.start(task["task_id"])
        execute_task(task, conn.send, controls.should_stop, controls.runs_to_stop)
        conn.send({"type": "task_end", "task_id": task["task_id"]})


class _Controls:
    """The control messages a worker reads between updates: ("cancel", task_id),
    ("cancel_run", task_id, run_id), and None to stop the worker."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        self.stopping = False
        self.task_id: str | None = None
        self.cancelled = False
        self.cancelled_runs: set[str] = set()

    def start(self, task_id: str) -> None:
        self.task_id, self.cancelled, self.cancelled_runs = task_id, False, set()

    def _read(self) -> None:
        while self.conn.poll():
            control = self.conn.recv()
            if control is None:
                self.stopping = True
            elif control == ("cancel", self.task_id):
                self.cancelled = True
            elif control[:2] == ("cancel_run", self.task_id):
                self.cancelled_runs.add(control[2])

    def should_stop(self) -> bool:
        self._read()
        return self.stopping or self.cancelled

    def runs_to_stop(self) -> set[str]:
        self._read()
        return set(self.cancelled_runs)


class _Worker:
    def __init__(self, context, core: int) -> None:
        self.core = core
        self.conn, child = context.Pipe()
        self.process = context.Process(target=worker_main, args=(child, core), daemon=True)
        self.process.start()
        child.close()
        self.task: dict[str, Any] | None = None
        self.open_runs: set[str] = set()


class LocalExecutor:
    """Worker processes started with `spawn`, as many as cores by default."""

    name = "local"

    def __init__(self, on_message: OnMessage, workers: int | None = None) -> None:
        self.on_message = on_message
        self.max_workers = max(1, workers or os.cpu_count() or 1)
        self._context = multiprocessing.get_context("spawn")
        self._workers: list[_Worker] = []
        self._pending: deque[dict[str, Any]] = deque()
        self._lock = threading.RLock()
        self._running = True
        self._thread = threading.Thread(target=self._loop, name="local-executor", daemon=True)
        self._thread.start()

    def submit(self, task: dict[str, Any]) -> None:
        with self._lock:
            self._pending.append(task)
            self._dispatch()

    def cancel(self, task_id: str) -> bool:
        """Cancel a whole task: every run it still has."""
        with self._lock:
            for task in list(self._pending):
                if task["task_id"] == task_id:
                    self._pending.remove(task)
                    for run in task["runs"]:
                        self.on_message({"type": "cancelled", "run_id": run["run_id"]})
                    return True
            worker = self._worker_of(task_id)
            if worker is not None:
                worker.conn.send(("cancel", task_id))
                return True
        return False

    def cancel_run(self, task_id: str, run_id: str) -> bool:
        """Cancel one run of a PPO task; the task's other runs go on."""
        with self._lock:
            for i, task in enumerate(self._pending):
                if task["task_id"] == task_id:
                    return self._drop_pending_run(i, run_id)
            worker = self._worker_of(task_id)
            if worker is not None and run_id in worker.open_runs:
                worker.conn.send(("cancel_run", task_id, run_id))
                return True
        return False

    def _drop_pending_run(self, index: int, run_id: str) -> bool:
        task = self._pending[index]
        runs = [run for run in task["runs"] if run["run_id"] != run_id]
        if len(runs) == len(task["runs"]):
            return False
        if runs:
            self._pending[index] = {**task, "runs": runs}
        else:
            del self._pending[index]
        self.on_message({"type": "cancelled", "run_id": run_id})
        return True

    def _worker_of(self, task_id: str) -> _Worker | None:
        return next(
            (w for w in self._workers if w.task is not None and w.task["task_id"] == task_id),
            None,
        )

    def worker_pids(self) -> list[int]:
        with self._lock:
            return [w.process.pid for w in self._workers if w.process.pid is not None]

    def _dispatch(self) -> None:
        while self._pending:
            idle = next((w for w in self._workers if w.task is None), None)
            if idle is None:
                if len(self._workers) >= self.max_workers:
                    return
                taken = {w.core for w in self._workers}
                core = next(c for c in range(len(self._workers) + 1) if c not in taken)
                idle = _Worker(self._context, core)
                self._workers.append(idle)
            task = self._pending.popleft()
            idle.task = task
            idle.open_runs = {run["run_id"] for run in task["runs"]}
            idle.conn.send(("task", task))

    def _loop(self) -> None:
        while self._running:
            with self._lock:
                connections = {w.conn: w for w in self._workers}
            if not connections:
                threading.Event().wait(0.05)
                continue
            for conn in wait(list(connections), timeout=0.2):
                worker = connections[conn]
                try:
                    message = conn.recv()
                except (EOFError, OSError):
                    self._lost(worker)
                    continue
                self._handle(worker, message)
            with self._lock:
                for worker in list(self._workers):
                    if not worker.process.is_alive() and not worker.conn.poll():
                        self._lost(worker)

    def _handle(self, worker: _Worker, message: dict[str, Any]) -> None:
        if message["type"] == "task_end":
            with self._lock:
                worker.task = None
                worker.open_runs = set()
                self._dispatch()
            return
        if message["type"] in FINAL:
            worker.open_runs.discard(message["run_id"])
        self.on_message(message)

    def _lost(self, worker: _Worker) -> None:
        with self._lock:
            if worker not in self._workers:
                return
            self._workers.remove(worker)
            worker.process.join(timeout=1)
            code = worker.process.exitcode
            reason = (
                f"the worker process was killed by signal {-code}"
                if code and code < 0
                else f"the worker process exited with code {code}"
            )
            for run_id in sorted(worker.open_runs):
                self.on_message({"type": "failed", "run_id": run_id, "error": reason})
            worker.conn.close()
            if self._running:
                self._dispatch()

    def shutdown(self) -> None:
        self._running = False
        with self._lock:
            workers = list(self._workers)
        for worker in workers:
            with contextlib.suppress(OSError):  # already gone
                worker.conn.send(None)
        for worker in workers:
            worker.process.join(timeout=3)
            if worker.process.is_alive():
                worker.process.terminate()
                worker.process.join(timeout=2)
        self._thread.join(timeout=2)


def ray_task(task: dict[str, Any], cancels=None):
    """A Ray streaming task: the worker's reports, as they come. `cancels` (a `RunCancels`
    actor) names the runs of the task to stop on their own; it is asked between updates."""
    from tl_core.runs.worker import execute_task

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    reports: queue.Queue = queue.Queue()
    end = object()

    def runs_to_stop() -> set[str]:
        if cancels is None:
            return set()
        import ray

        return ray.get(cancels.runs.remote(task["task_id"]))

    def run() -> None:
        try:
            execute_task(task, reports.put, lambda: False, runs_to_stop)
        finally:
            reports.put(end)

    threading.Thread(target=run, daemon=True).start()
    while (report := reports.get()) is not end:
        yield report


class RunCancels:
    """A Ray actor, one per executor: the runs cancelled on their own, by task."""

    def __init__(self) -> None:
        self._runs: dict[str, set[str]] = {}

    def cancel(self, task_id: str, run_id: str) -> None:
        self._runs.setdefault(task_id, set()).add(run_id)

    def runs(self, task_id: str) -> set[str]:
        return self._runs.get(task_id, set())

    def forget(self, task_id: str) -> None:
        self._runs.pop(task_id, None)


class RayExecutor:
    """Ray tasks (one CPU each), streaming their reports back while they train.

    A task is what the manager makes of its runs: a PPO seed group of up to
    `tl_core.runs.manager.DEFAULT_GROUP_SIZE` (10) runs unless `RunManager(group_size=...)`
    says otherwise, trained in one process on its one CPU, or a tabular config's seeds.

    `address=None` starts a local Ray; `address="auto"` or "ray://host:10001" joins a
    cluster, whose nodes need this package installed. Cancelling a task kills its worker;
    cancelling one run of a group (`cancel_run`) goes through a small actor that the task
    asks between updates, and the group's other runs go on.
    """

    name = "ray"

    def __init__(
        self, on_message: OnMessage, address: str | None = None, num_cpus: int | None = None
    ) -> None:
        try:
            import ray
        except ImportError:
            raise RuntimeError(
                "the ray executor needs Ray: pip install 'time-limits-rl[ray]'"
            ) from None
        self._ray = ray
        if not ray.is_initialized():
            options: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "ignore_reinit_error": True,
            }
            if address is not None:
                options["address"] = address
            else:
                options["num_cpus"] = num_cpus or os.cpu_count()
            ray.init(**options)
        self._remote = ray.remote(num_cpus=1)(ray_task).options(num_returns="streaming")
        self._cancels = ray.remote(num_cpus=0)(RunCancels).remote()
        self.on_message = on_message
        self._tasks: dict[str, Any] = {}
        self._cancelled: set[str] = set()
        self._lock = threading.Lock()

    def submit(self, task: dict[str, Any]) -> None:
        generator = self._remote.remote(task, self._cancels)
        with self._lock:
            self._tasks[task["task_id"]] = generator
        threading.Thread(target=self._follow, args=(task, generator), daemon=True).start()

    def _follow(self, task: dict[str, Any], generator) -> None:
        open_runs = {run["run_id"] for run in task["runs"]}
        try:
            for reference in generator:
                message = self._ray.get(reference)
                if message["type"] in FINAL:
                    open_runs.discard(message["run_id"])
                self.on_message(message)
        except Exception as error:
            cancelled = task["task_id"] in self._cancelled
            for run_id in sorted(open_runs):
                if cancelled:
                    self.on_message({"type": "cancelled", "run_id": run_id})
                else:
                    self.on_message(
                        {
                            "type": "failed",
                            "run_id": run_id,
                            "error": f"the Ray task failed: {type(error).__name__}",
                        }
                    )
        finally:
            with self._lock:
                self._tasks.pop(task["task_id"], None)
            with contextlib.suppress(Exception):  # Ray may be shutting down
                self._cancels.forget.remote(task["task_id"])

    def cancel(self, task_id: str) -> bool:
        with self._lock:
            generator = self._tasks.get(task_id)
            if generator is None:
                return False
            self._cancelled.add(task_id)
        self._ray.cancel(generator, force=True)
        return True

    def cancel_run(self, task_id: str, run_id: str) -> bool:
        with self._lock:
            if task_id not in self._tasks:
                return False
        self._cancels.cancel.remote(task_id, run_id)
        return True

    def shutdown(self) -> None:
        with self._lock:
            ids = list(self._tasks)
        for task_id in ids:
            self.cancel(task_id)

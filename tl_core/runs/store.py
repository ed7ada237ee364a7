"""The run store: one SQLite file in WAL mode.

Tables:
- `runs`: one row per run: its key, preset, agent, seed and config, its status (queued,
  running, done, failed, cancelled), timestamps, progress, final metrics, error text, the
  process that owns it while it is queued or running, and its latest checkpoint.
- `curve`: the learning curve, one row per evaluation point.
- `snapshots`: the arrays the views need (Q tables, policy weights, ...) at intervals, as
  `.npz` bytes (read back without pickle); only the newest `retention` per run are kept.
- `checkpoints`: paths of PPO checkpoint files, for resuming a failed run.
- `resumes`: the steps a run went on from a checkpoint (its environments started new
  episodes there, so its numbers differ from an uninterrupted run's from that step on).
- `probe_results`: what `tl probe` measured, one row per (target, settings, steps, seeds,
  probes, probe code version), as its JSON; `shipped` marks rows imported from static/.

Each method is one transaction, so a process killed mid-write leaves the file as it was
before or after that write. Reads may come from any process; a run manager is the only writer
of the runs it owns.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import shutil
import socket
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from tl_core.runs.spec import RunSpec

STATUSES = ("queued", "running", "done", "failed", "cancelled")
ACTIVE = ("queued", "running")
FINAL_STATUSES = ("done", "failed", "cancelled")
REUSABLE = ("queued", "running", "done")
SCHEMA_VERSION = 1

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY,
    key TEXT NOT NULL,
    preset TEXT NOT NULL,
    kind TEXT NOT NULL,
    agent TEXT NOT NULL,
    seed INTEGER NOT NULL,
    config TEXT NOT NULL,
    version TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('queued','running','done','failed','cancelled')),
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    updated REAL NOT NULL,
    step INTEGER NOT NULL DEFAULT 0,
    total_steps INTEGER,
    metrics TEXT,
    error TEXT,
    owner TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    checkpoint TEXT,
    cancel_requested INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS runs_by_key ON runs (key, created);
CREATE INDEX IF NOT EXISTS runs_by_preset ON runs (preset, created);
CREATE TABLE IF NOT EXISTS curve (
    run_id TEXT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    step INTEGER NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (run_id, step)
);
CREATE TABLE IF NOT EXISTS snapshots (
    run_id TEXT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    step INTEGER NOT NULL,
    created REAL NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (run_id, step)
);
CREATE TABLE IF NOT EXISTS checkpoints (
    run_id TEXT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    step INTEGER NOT NULL,
    path TEXT NOT NULL,
    created REAL NOT NULL,
    PRIMARY KEY (run_id, step)
);
CREATE TABLE IF NOT EXISTS resumes (
    run_id TEXT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    step INTEGER NOT NULL,
    created REAL NOT NULL,
    PRIMARY KEY (run_id, step)
);
CREATE TABLE IF NOT EXISTS probe_results (
    key TEXT PRIMARY KEY,
    target TEXT NOT NULL,
    created REAL NOT NULL,
    shipped INTEGER NOT NULL DEFAULT 0,
    result TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS probe_results_by_created ON probe_results (created);
"""


class StoreError(RuntimeError):
    """The store cannot be opened or written: the message names the file and the cause."""


def default_store_path() -> Path:
    from tl_core.paths import data_dir

    return data_dir() / "runs.sqlite"


def _start_time(pid: int) -> str:
    """When the process started (clock ticks since boot, from /proc), or "" where unknown.
    With it an owner tag names one process even after its pid is reused."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat.rpartition(")")[2].split()[19]  # field 22, counted after the command name


def this_process() -> str:
    """An owner tag: host, pid, the process's start time and a random part."""
    pid = os.getpid()
    return f"{socket.gethostname()}:{pid}:{_start_time(pid)}:{uuid.uuid4().hex[:8]}"


def owner_is_alive(owner: str | None) -> bool:
    """Whether the process behind an owner tag is still running (same host only)."""
    if not owner:
        return False
    host, _, rest_text = owner.partition(":")
    pid_text, *rest = rest_text.split(":")
    if host != socket.gethostname() or not pid_text.isdigit():
        return True  # another machine's process: we cannot tell, so we do not touch its runs
    try:
        os.kill(int(pid_text), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    started = rest[0] if len(rest) == 2 else ""  # older tags have no start time
    return not started or _start_time(int(pid_text)) in (started, "")


def encode_arrays(arrays: dict[str, Any]) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **{k: np.asarray(v) for k, v in arrays.items()})
    return buffer.getvalue()


def decode_arrays(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


LOW_DISK_BYTES = 1 << 20


def why_unwritable(path: Path, error: sqlite3.Error) -> str:
    """The likely cause behind SQLite's terse words ("disk I/O error"), found by looking."""
    files = [path, path.with_name(path.name + "-wal"), path.parent]
    if any(f.exists() and not os.access(f, os.W_OK) for f in files):
        return " (the file or its folder is read-only)"
    with contextlib.suppress(OSError):
        if shutil.disk_usage(path.parent).free < LOW_DISK_BYTES:
            return " (the disk is full)"
    text = str(error).lower()
    if "readonly" in text:
        return " (the file or its folder is read-only)"
    if "full" in text:
        return " (the disk is full)"
    if "locked" in text or "busy" in text:
        return " (another process has held it for too long)"
    return ""


class RunStore:
    def __init__(self, path: str | Path | None = None, timeout: float = 30.0) -> None:
        # absolute: checkpoint paths are stored as given, and a process started in another
        # directory must find them to resume
        self.path = (Path(path) if path is not None else default_store_path()).absolute()
        self._lock = threading.RLock()  # one connection, shared by the manager's threads
        self._nested = 0  # depth of transactions on the connection (callers hold the lock)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(
                self.path, timeout=timeout, isolation_level=None, check_same_thread=False
            )
            self._db.row_factory = sqlite3.Row
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute("PRAGMA foreign_keys=ON")
            with self._transaction():
                for statement in filter(str.strip, SCHEMA.split(";")):
                    self._db.execute(statement)
                self._db.execute(
                    "INSERT OR IGNORE INTO meta (key, value) VALUES ('schema', ?)",
                    (str(SCHEMA_VERSION),),
                )
        except (sqlite3.Error, OSError, StoreError) as error:
            raise StoreError(f"cannot open the run store {self.path}: {error}") from None

    # -- plumbing --------------------------------------------------------------------------------

    @contextlib.contextmanager
    def atomically(self) -> Iterator[None]:
        """Writes made inside happen all together or, if anything fails, not at all."""
        with self._lock, self._transaction():
            yield

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        if self._nested:  # inside `atomically`: the outer transaction commits or rolls back
            self._nested += 1
            try:
                yield self._db
            finally:
                self._nested -= 1
            return
        self._nested = 1
        try:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                if self._db.in_transaction:  # SQLite rolls back by itself on some errors
                    self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
        except sqlite3.Error as error:
            raise StoreError(
                f"cannot write the run store {self.path}: {error}"
                + why_unwritable(self.path, error)
            ) from None
        finally:
            self._nested = 0

    def _write(self, sql: str, params: tuple = ()) -> None:
        with self._lock, self._transaction() as db:
            db.execute(sql, params)

    def _read(self, sql: str, params: tuple = ()) -> list[sqlite3.Row]:
        try:
            with self._lock:
                return self._db.execute(sql, params).fetchall()
        except sqlite3.Error as error:
            raise StoreError(f"cannot read the run store {self.path}: {error}") from None

    def close(self) -> None:
        """Close the connection, once no other thread is using it (closing it under a
        thread that is crashes the process)."""
        with self._lock:
            self._db.close()

    def integrity_check(self) -> str:
        return self._read("PRAGMA integrity_check")[0][0]

    # -- runs ------------------------------------------------------------------------------------

    def create_run(self, spec: RunSpec, owner: str, total_steps: int | None) -> str:
        run_id = uuid.uuid4().hex[:12]
        now = time.time()
        self._write(
            "INSERT INTO runs (id, key, preset, kind, agent, seed, config, version, status, "
            "created, updated, total_steps, owner) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
            (
                run_id,
                spec.key,
                spec.preset,
                spec.kind,
                spec.agent,
                spec.seed,
                json.dumps(spec.config, sort_keys=True),
                spec.version,
                "queued",
                now,
                now,
                total_steps,
                owner,
            ),
        )
        return run_id

    def find_reusable(self, key: str) -> dict[str, Any] | None:
        """The newest queued, running or finished run with this key whose owner still lives
        (a queued or running run of a dead process is not reusable: it will never finish)."""
        rows = self._read(
            "SELECT * FROM runs WHERE key = ? AND status IN ('queued','running','done') "
            "ORDER BY created DESC",
            (key,),
        )
        for row in rows:
            run = _run(row)
            if run["status"] == "done" or owner_is_alive(run["owner"]):
                return run
        return None

    def with_key(self, key: str) -> list[dict[str, Any]]:
        """Every run with this key, oldest first."""
        rows = self._read("SELECT * FROM runs WHERE key = ? ORDER BY created", (key,))
        return [_run(row) for row in rows]

    def latest(self, key: str) -> dict[str, Any] | None:
        """The newest run with this key, whatever its status."""
        rows = self._read("SELECT * FROM runs WHERE key = ? ORDER BY created DESC LIMIT 1", (key,))
        return _run(rows[0]) if rows else None

    def get(self, run_id: str) -> dict[str, Any] | None:
        rows = self._read("SELECT * FROM runs WHERE id = ?", (run_id,))
        return _run(rows[0]) if rows else None

    def list(self, preset: str | None = None, status: str | None = None) -> list[dict[str, Any]]:
        sql, params = "SELECT * FROM runs", []
        clauses = []
        if preset is not None:
            clauses.append("preset = ?")
            params.append(preset)
        if status is not None:
            clauses.append("status = ?")
            params.append(status)
        if clauses:
            sql += " WHERE " + " AND ".join(clauses)
        return [_run(row) for row in self._read(sql + " ORDER BY created", tuple(params))]

    def mark_running(self, run_id: str, owner: str) -> None:
        now = time.time()
        self._write(
            "UPDATE runs SET status='running', started=COALESCE(started, ?), updated=?, owner=?, "
            "attempts=attempts+1, error=NULL WHERE id=?",
            (now, now, owner, run_id),
        )

    def set_progress(self, run_id: str, step: int) -> None:
        self._write(
            "UPDATE runs SET step=?, updated=? WHERE id=?", (int(step), time.time(), run_id)
        )

    def finish(
        self, run_id: str, status: str, metrics: dict | None = None, error: str | None = None
    ) -> None:
        if status not in ("done", "failed", "cancelled"):
            raise ValueError(f"not a final status: {status}")
        now = time.time()
        self._write(
            "UPDATE runs SET status=?, finished=?, updated=?, metrics=COALESCE(?, metrics), "
            "error=?, owner=NULL WHERE id=?",
            (status, now, now, json.dumps(metrics) if metrics is not None else None, error, run_id),
        )

    def fail_if_active(self, run_id: str, error: str) -> bool:
        """Mark a queued or running run failed; a run that ended meanwhile is left alone."""
        now = time.time()
        with self._lock, self._transaction() as db:
            changed = db.execute(
                "UPDATE runs SET status='failed', finished=?, updated=?, error=?, owner=NULL "
                "WHERE id=? AND status IN ('queued','running')",
                (now, now, error, run_id),
            ).rowcount
        return changed > 0

    def requeue(self, run_id: str, owner: str) -> None:
        self._write(
            "UPDATE runs SET status='queued', finished=NULL, updated=?, owner=?, error=NULL "
            "WHERE id=?",
            (time.time(), owner, run_id),
        )

    def request_cancel(self, run_id: str) -> None:
        """Ask the process that trains the run to stop it (it checks twice a second)."""
        self._write(
            "UPDATE runs SET cancel_requested=1, updated=? WHERE id=?", (time.time(), run_id)
        )

    def cancel_requests(self, owner: str) -> list[str]:
        rows = self._read(
            "SELECT id FROM runs WHERE owner=? AND cancel_requested=1 AND status "
            "IN ('queued','running')",
            (owner,),
        )
        return [row[0] for row in rows]

    def fail_orphans(self) -> list[str]:
        """Runs left queued or running by a process that died: failed, with the reason."""
        orphans = [
            run
            for run in self.list()
            if run["status"] in ACTIVE and not owner_is_alive(run["owner"])
        ]
        for run in orphans:
            self.fail_if_active(
                run["id"], "interrupted: the process that ran it ended before it finished"
            )
        return [run["id"] for run in orphans]

    def delete(self, run_id: str) -> bool:
        with self._lock, self._transaction() as db:
            paths = [
                row[0]
                for row in db.execute("SELECT path FROM checkpoints WHERE run_id=?", (run_id,))
            ]
            deleted = db.execute("DELETE FROM runs WHERE id=?", (run_id,)).rowcount > 0
        for path in paths:
            self._remove_own_file(path)
        return deleted

    def _remove_own_file(self, path: str) -> None:
        """Delete a checkpoint file only if the store made it (never a shipped one)."""
        own = (self.path.parent / f"{self.path.stem}-checkpoints").resolve()
        target = Path(path).resolve()
        if own in target.parents:
            target.unlink(missing_ok=True)

    # -- what a run produces ---------------------------------------------------------------------

    def add_curve_point(self, run_id: str, step: int, point: dict[str, Any]) -> None:
        with self._lock, self._transaction() as db:
            db.execute(
                "INSERT OR REPLACE INTO curve (run_id, step, data) VALUES (?,?,?)",
                (run_id, int(step), json.dumps(point)),
            )
            db.execute(
                "UPDATE runs SET step=MAX(step, ?), updated=? WHERE id=?",
                (int(step), time.time(), run_id),
            )

    def curve(self, run_id: str) -> list[dict[str, Any]]:
        rows = self._read("SELECT data FROM curve WHERE run_id=? ORDER BY step", (run_id,))
        return [json.loads(row[0]) for row in rows]

    def add_snapshot(
        self, run_id: str, step: int, arrays: dict[str, Any], retention: int = 10
    ) -> None:
        data = encode_arrays(arrays)
        with self._lock, self._transaction() as db:
            db.execute(
                "INSERT OR REPLACE INTO snapshots (run_id, step, created, data) VALUES (?,?,?,?)",
                (run_id, int(step), time.time(), data),
            )
            db.execute(
                "DELETE FROM snapshots WHERE run_id=? AND step NOT IN (SELECT step FROM "
                "snapshots WHERE run_id=? ORDER BY step DESC LIMIT ?)",
                (run_id, run_id, max(1, retention)),
            )

    def latest_snapshot(self, run_id: str) -> tuple[int, dict[str, np.ndarray]] | None:
        rows = self._read(
            "SELECT step, data FROM snapshots WHERE run_id=? ORDER BY step DESC LIMIT 1", (run_id,)
        )
        if not rows:
            return None
        return int(rows[0][0]), decode_arrays(rows[0][1])

    def snapshot_steps(self, run_id: str) -> list[int]:
        rows = self._read("SELECT step FROM snapshots WHERE run_id=? ORDER BY step", (run_id,))
        return [int(row[0]) for row in rows]

    def add_checkpoint(self, run_id: str, step: int, path: str, keep: int = 2) -> None:
        with self._lock, self._transaction() as db:
            db.execute(
                "INSERT OR REPLACE INTO checkpoints (run_id, step, path, created) VALUES (?,?,?,?)",
                (run_id, int(step), str(path), time.time()),
            )
            db.execute("UPDATE runs SET checkpoint=? WHERE id=?", (str(path), run_id))
            old = [
                row[0]
                for row in db.execute(
                    "SELECT path FROM checkpoints WHERE run_id=? ORDER BY step DESC LIMIT -1 "
                    "OFFSET ?",
                    (run_id, keep),
                )
            ]
            db.execute(
                "DELETE FROM checkpoints WHERE run_id=? AND step NOT IN (SELECT step "
                "FROM checkpoints WHERE run_id=? ORDER BY step DESC LIMIT ?)",
                (run_id, run_id, keep),
            )
        for path_text in old:
            if path_text != str(path):
                self._remove_own_file(path_text)

    def checkpoints(self, run_id: str) -> dict[int, str]:
        """The run's kept checkpoints (`add_checkpoint` keeps the last two): step -> path."""
        rows = self._read(
            "SELECT step, path FROM checkpoints WHERE run_id=? ORDER BY step", (run_id,)
        )
        return {int(step): str(path) for step, path in rows}

    def add_resume(self, run_id: str, step: int) -> None:
        self._write(
            "INSERT OR REPLACE INTO resumes (run_id, step, created) VALUES (?,?,?)",
            (run_id, int(step), time.time()),
        )

    def resumes(self, run_id: str) -> list[int]:
        """The steps the run went on from a checkpoint, in order."""
        rows = self._read("SELECT step FROM resumes WHERE run_id=? ORDER BY step", (run_id,))
        return [int(row[0]) for row in rows]

    def checkpoint_dir(self, run_id: str) -> Path:
        return self.path.parent / f"{self.path.stem}-checkpoints" / run_id

    # -- what `tl probe` measured ----------------------------------------------------------------

    def add_probe_result(self, result: dict[str, Any], shipped: bool = False) -> str:
        """Store a probe result (`ProbeResult.to_json()`, with its `code_version` and
        `created`); a measured one replaces the row of the same key, a shipped one never
        replaces anything. Returns the key."""
        key = probe_result_key(result)
        verb = "INSERT OR IGNORE" if shipped else "INSERT OR REPLACE"
        self._write(
            f"{verb} INTO probe_results (key, target, created, shipped, result) VALUES (?,?,?,?,?)",
            (
                key,
                result["target"],
                float(result.get("created") or time.time()),
                int(shipped),
                json.dumps(result, sort_keys=True),
            ),
        )
        return key

    def probe_results(self) -> list[dict[str, Any]]:
        """Every stored probe result, newest first: key, target, created, shipped, result."""
        rows = self._read("SELECT * FROM probe_results ORDER BY created DESC, key")
        return [
            {**dict(row), "shipped": bool(row["shipped"]), "result": json.loads(row["result"])}
            for row in rows
        ]


def probe_result_key(result: dict[str, Any]) -> str:
    """A stable hash of what a probe result answers for: target, settings, steps, seeds,
    the probe runs and the version of the probe code that measured it."""
    identity = {
        "target": result["target"],
        "settings": result.get("settings", {}),
        "steps": result.get("steps"),
        "seeds": result.get("seeds", []),
        "probes": sorted(result.get("evidence", {})),
        "code_version": result.get("code_version", ""),
    }
    text = json.dumps(identity, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _run(row: sqlite3.Row) -> dict[str, Any]:
    run = dict(row)
    run["config"] = json.loads(run["config"])
    run["metrics"] = json.loads(run["metrics"]) if run["metrics"] else None
    return run

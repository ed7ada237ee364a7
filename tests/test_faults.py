"""Faults a classroom server meets: workers killed again and again, the server killed while it
writes, a damaged checkpoint, and a store whose disk fills up or turns read-only."""

from __future__ import annotations

import asyncio
import ctypes
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import websockets

from tests.dashboard_support import ServeProcess
from tests.test_runs import pendulum_specs, wait_for
from tests.viser_client import ProtocolClient, run_coroutine
from tl_core.runs import RunManager, RunStore

FINAL = {"done", "failed", "cancelled"}


def test_twenty_worker_kills_leave_every_run_failed_or_resumed(tmp_path):
    path = tmp_path / "runs.sqlite"
    kills, resumed, submitted = 0, set(), []
    pid_of_run: dict[str, int] = {}
    lock = threading.Lock()

    def follow(run_id):
        def on_event(event):
            if event["type"] == "started":
                with lock:
                    pid_of_run[run_id] = event["pid"]

        return on_event

    deadline = time.monotonic() + 480
    with RunManager(path, workers=2) as manager:
        seed = 0
        while kills < 20:
            assert time.monotonic() < deadline, f"only {kills} kills"
            active = [r for r in submitted if manager.get(r)["status"] not in FINAL]
            if len(active) < 2:  # keep two runs training, so a kill always finds a victim
                [run] = manager.submit(pendulum_specs(40_960, seeds=(seed,)))
                manager.subscribe(run.run_id, follow(run.run_id))
                submitted.append(run.run_id)
                seed += 1
                continue
            running = [r for r in active if manager.get(r)["status"] == "running"]
            # Runs already resumed are left to finish, so some resumed runs reach the end.
            victim = next((r for r in running if r in pid_of_run and r not in resumed), None)
            if victim is None:
                time.sleep(0.1)
                continue
            to_resume = kills % 2 == 1  # every other kill is resumed from its checkpoint
            if to_resume:
                assert wait_for(lambda v=victim: manager.get(v)["checkpoint"], timeout=60)
            time.sleep(0.2 * (kills % 5))  # at different moments of its training
            os.kill(pid_of_run.pop(victim), signal.SIGKILL)
            kills += 1
            assert manager.wait([victim], timeout=60)[victim] == "failed"
            run = manager.get(victim)
            assert "killed by signal 9" in run["error"]
            if to_resume:
                manager.resume(victim)
                resumed.add(victim)
        statuses = manager.wait(submitted, timeout=600)
    assert set(statuses.values()) <= {"done", "failed"}, statuses
    store = RunStore(path)
    assert store.integrity_check() == "ok"
    stored = {run["id"]: run for run in store.list()}
    assert set(stored) == set(submitted)  # none lost
    for run_id in submitted:
        run = stored[run_id]
        assert run["status"] in {"done", "failed"}, run  # none stuck in "running"
        if run["status"] == "done":
            assert run["metrics"]["steps"] == 40_960
            steps = [p["step"] for p in store.curve(run_id)]
            assert steps == sorted(steps) and len(steps) == len(set(steps))
    assert len(resumed) == 10
    assert all(stored[r]["status"] == "done" and stored[r]["attempts"] >= 2 for r in resumed)
    store.close()


def tl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=300
    )


def curve_rows(path: Path) -> int:
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)
    try:
        return db.execute("SELECT COUNT(*) FROM curve").fetchone()[0]
    finally:
        db.close()


async def change_settings(url: str, seconds: float) -> None:
    """A page that keeps asking for new runs (each time limit is a new config), until the
    server it talks to is killed under it."""
    client = ProtocolClient(url)
    try:
        await client.connect()
        await client.wait_for_gui("Time limit T")
        deadline = time.monotonic() + seconds
        limit = 1
        while time.monotonic() < deadline and not client.closed:
            limit = limit % 8 + 1
            await client.set("Time limit T", limit)
            await client.set("Seeds", 1 + limit % 10)
            await client.receive(0.4)
        await client.close()
    except (OSError, TimeoutError, websockets.ConnectionClosed):
        return  # the server was killed: what this test does to it


def test_killing_the_server_while_it_writes_keeps_the_store_whole(tmp_path):
    path = tmp_path / "runs.sqlite"
    trained = tl("train", "two-goal-gridworld", "--seeds", "3", "--store", str(path), "--json")
    assert trained.returncode == 0, trained.stderr
    assert json.loads(trained.stdout)["seeds"] == [0, 1000, 2000]
    store = RunStore(path)
    before = {run["id"]: run["metrics"] for run in store.list()}
    assert len(before) == 3
    curves = {run_id: store.curve(run_id) for run_id in before}
    store.close()
    for attempt in range(3):
        serve = ServeProcess(path)
        pages = threading.Thread(
            target=asyncio.run, args=(change_settings(serve.url, 60),), daemon=True
        )
        pages.start()
        enough = curve_rows(path) + 5 * attempt
        assert wait_for(lambda enough=enough: curve_rows(path) > enough, timeout=60)
        time.sleep(0.05 * attempt)  # into the middle of writing
        serve.process.kill()
        serve.process.wait()
        pages.join(timeout=30)
        store = RunStore(path)
        assert store.integrity_check() == "ok"
        for run_id, metrics in before.items():
            run = store.get(run_id)
            assert run["status"] == "done" and run["metrics"] == metrics
            assert store.curve(run_id) == curves[run_id]
        store.close()
    with RunManager(path, workers=1) as manager:  # what the dead server held is not left running
        assert wait_for(
            lambda: all(run["status"] in FINAL for run in manager.runs()), timeout=30
        ), [(r["status"], r["owner"]) for r in manager.runs() if r["status"] not in FINAL]


def test_ctrl_c_stops_the_server_whichever_thread_the_kernel_hands_it_to(tmp_path):
    """Linux gives a process's SIGINT to any thread that does not block it; handed to one of
    the server's threads, it must still stop the server (it once left `tl serve` up)."""
    # SIGINT as from a terminal, even where the tests run as a background job (whose children
    # start with it ignored); `env` execs the server, so the pid is the server's
    serve = ServeProcess(
        tmp_path / "runs.sqlite", workers=1, prefix=("env", "--default-signal=INT")
    )
    try:
        pid = serve.process.pid
        others = [int(tid) for tid in os.listdir(f"/proc/{pid}/task") if int(tid) != pid]
        takers = [tid for tid in others if not blocks_sigint(pid, tid)]
        assert takers, f"every thread but the main one blocks SIGINT: {others}"
        libc = ctypes.CDLL(None, use_errno=True)
        assert libc.tgkill(pid, takers[0], signal.SIGINT) == 0, os.strerror(ctypes.get_errno())
        try:
            output, _ = serve.process.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            pytest.fail("tl serve still up 30 s after Ctrl-C reached one of its threads")
        assert serve.process.returncode == 0, output
        assert "stopping" in output
    finally:
        serve.stop()


def blocks_sigint(pid: int, tid: int) -> bool:
    status = Path(f"/proc/{pid}/task/{tid}/status").read_text()
    blocked = int(
        next(line for line in status.splitlines() if line.startswith("SigBlk:")).split()[1], 16
    )
    return bool(blocked & (1 << (signal.SIGINT - 1)))


def test_resuming_from_a_damaged_checkpoint_names_the_file(tmp_path):
    path = tmp_path / "runs.sqlite"
    with RunManager(path, workers=1) as manager:
        [run] = manager.submit(pendulum_specs(1_000_000))
        assert wait_for(lambda: manager.get(run.run_id)["checkpoint"] is not None, timeout=120)
        for pid in manager.executor.worker_pids():
            os.kill(pid, signal.SIGKILL)
        assert manager.wait([run.run_id], timeout=30)[run.run_id] == "failed"
        checkpoint = Path(manager.get(run.run_id)["checkpoint"])
    checkpoint.write_bytes(checkpoint.read_bytes()[:100])
    completed = tl("runs", "resume", run.run_id, "--store", str(path))
    assert completed.returncode == 1
    assert str(checkpoint) in completed.stderr and "not a readable checkpoint" in completed.stderr
    assert "Traceback" not in completed.stderr
    assert RunStore(path).get(run.run_id)["status"] == "failed"  # still there, resumable later


async def ask_for_runs(url: str, seeds: int) -> ProtocolClient:
    client = ProtocolClient(url)
    await client.connect()
    await client.wait_for_gui("Seeds")
    await client.set("Seeds", seeds)
    return client


async def page_still_served(url: str) -> None:
    client = ProtocolClient(url)
    await client.connect()
    await client.wait_for_gui("View")
    await client.close()


def statuses(path: Path, inside: tuple[str, ...] = ()) -> list[str]:
    """The status of each run in the store at `path`, as the processes under `inside` see it."""
    listed = subprocess.run(
        [*inside, sys.executable, "-c", LIST_STATUSES, str(path)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    return json.loads(listed.stdout)


LIST_STATUSES = (
    "import json, sys; from tl_core.runs import RunStore; "
    "print(json.dumps([r['status'] for r in RunStore(sys.argv[1]).list()]))"
)


def unwritable_then_fixed(
    serve: ServeProcess, path: Path, break_it, fix_it, cause: str, inside: tuple[str, ...] = ()
) -> None:
    """Break the store, ask for runs, get the cause; fix it, ask again, get the runs.
    `inside` runs a command where the server is (its mount namespace), when not here."""

    async def scenario() -> None:
        client = await ask_for_runs(serve.url, 4)  # settles once first: the store works
        await client.receive(3)
        break_it()
        try:
            seen = len(client.notifications)
            await client.set("Seeds", 7)
            # Either the request is refused ("Cannot start the runs") or, when SQLite still had
            # room in its log for the new rows, the runs fail at their first write; runs that
            # were training when it broke fail too. Every one of those says where and why.
            await client.wait_for_notification("cannot write", after=seen)
            await client.receive(1)
            errors = client.notifications[seen:]
            assert errors and {title for title, _ in errors} <= {
                "Cannot start the runs",
                "A run failed",
            }, errors
            for _, body in errors:
                assert "cannot write" in body and str(path) in body and cause in body, body
            await page_still_served(serve.url)  # while it is broken, new pages still open
        finally:
            fix_it()
        count = len(statuses(path, inside))
        await client.set("Seeds", 9)
        for _ in range(100):
            await client.receive(0.2)
            now = statuses(path, inside)
            if len(now) > count and not {"queued", "running"} & set(now):
                break
        assert len(now) > count  # runs start again
        # and none is left "running" in the store: the failures it refused are written now
        assert not {"queued", "running"} & set(now), now
        await client.close()

    run_coroutine(scenario(), timeout=180)
    assert serve.process.poll() is None


def test_a_read_only_store_is_a_clear_error_and_the_server_stays_up(tmp_path):
    if shutil.which("chattr") is None:
        pytest.skip("needs chattr")
    path = tmp_path / "store" / "runs.sqlite"
    path.parent.mkdir()
    serve = ServeProcess(path)

    def chattr(flag: str) -> None:
        files = [path.parent, *path.parent.glob("runs.sqlite*")]
        subprocess.run(["chattr", flag, *map(str, files)], check=True, capture_output=True)

    try:
        chattr("+i")  # immutable: even root cannot write it, the way a read-only disk refuses
        chattr("-i")
    except subprocess.CalledProcessError:
        serve.stop()
        pytest.skip("this file system has no immutable flag")
    try:
        unwritable_then_fixed(serve, path, lambda: chattr("+i"), lambda: chattr("-i"), "read-only")
    finally:
        chattr("-i")
        serve.stop()


def test_a_full_disk_is_a_clear_error_and_the_server_stays_up(tmp_path):
    """The store on a small tmpfs of its own (in a private mount namespace), filled up."""
    folder = tmp_path / "small-disk"
    folder.mkdir()
    path = folder / "runs.sqlite"
    wrapper = (
        "unshare",
        "--mount",
        "--propagation",
        "private",
        "sh",
        "-c",
        'mount -t tmpfs -o size=64m tmpfs "$0" && exec "$@"',
        str(folder),
    )
    probe = subprocess.run([*wrapper[:-1], str(folder), "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f"no private mount namespace here: {probe.stderr.decode().strip()}")
    serve = ServeProcess(path, prefix=wrapper)
    inside = ["nsenter", "--target", str(serve.process.pid), "--mount", "--"]
    filler = folder / "filler"

    def fill() -> None:
        subprocess.run(
            [*inside, "sh", "-c", f"cat /dev/zero > {filler}"], capture_output=True, timeout=60
        )

    def free() -> None:
        subprocess.run([*inside, "rm", "-f", str(filler)], check=True, timeout=60)

    try:
        unwritable_then_fixed(serve, path, fill, free, "the disk is full", tuple(inside))
    finally:
        serve.stop()


def test_the_servers_limit_on_active_runs_holds_for_every_browser(tmp_path):
    from app.server import Dashboard
    from tests.dashboard_support import free_port

    board = Dashboard(port=free_port(), store=str(tmp_path / "runs.sqlite"), max_active_runs=3)

    async def scenario() -> None:
        client = ProtocolClient(board.url)
        await client.connect()
        await client.wait_for_gui("Seeds")
        seen = len(client.notifications)
        await client.set("Seeds", 10)  # ten seeds per agent: more than three new runs
        title, _body = await client.wait_for_notification("allows 3 at once", after=seen)
        assert title == "Not started"
        await client.close()

    try:
        run_coroutine(scenario(), timeout=120)
        assert board.manager.active_runs() <= 3
    finally:
        board.stop()

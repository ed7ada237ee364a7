"""The run store and manager: a real SQLite file, reuse, streaming, cancel, dead workers,
resume, crash consistency, the CLI, and Ray giving the local executor's numbers."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import tl_core  # noqa: F401
from tl_core.presets import get_preset, resolve
from tl_core.runs import RunManager, RunStore, specs_for
from tl_core.time_limits import Switches


def two_goal_specs(agent="standard", seeds=(0, 1000), steps=300):
    config, _ = resolve(get_preset("two-goal-gridworld"), [f"steps={steps}"])
    return specs_for("two-goal-gridworld", "tabular", config, Switches.parse(agent), seeds)


def pendulum_specs(steps, seeds=(0,), agent="standard", **overrides):
    settings = [
        f"steps={steps}",
        "eval_every=2048",
        "curve_eval_episodes=1",
        "eval_episodes=1",
        "rollout_steps=1024",
    ] + [f"{k}={v}" for k, v in overrides.items()]
    config, _ = resolve(get_preset("inverted-pendulum"), settings)
    return specs_for("inverted-pendulum", "ppo", config, Switches.parse(agent), seeds)


@pytest.fixture
def manager(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=2) as manager:
        yield manager


def wait_for(predicate, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_the_store_is_a_real_sqlite_file_in_wal_mode(manager, tmp_path):
    [a, b] = manager.submit(two_goal_specs())
    assert manager.wait([a.run_id, b.run_id], timeout=60) == {a.run_id: "done", b.run_id: "done"}
    db = sqlite3.connect(tmp_path / "runs.sqlite")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    rows = db.execute("SELECT id, preset, agent, seed, status FROM runs ORDER BY seed").fetchall()
    assert rows == [
        (a.run_id, "two-goal-gridworld", "standard", 0, "done"),
        (b.run_id, "two-goal-gridworld", "standard", 1000, "done"),
    ]
    points = db.execute("SELECT COUNT(*) FROM curve WHERE run_id=?", (a.run_id,)).fetchone()[0]
    assert points == 20
    step, arrays = manager.latest_snapshot(a.run_id)
    assert step == 300 and arrays["q"].shape == (25, 5)


def test_a_stored_run_is_reused_and_force_retrains_keeping_the_old(manager):
    first = manager.submit(two_goal_specs())
    manager.wait([s.run_id for s in first], timeout=60)
    again = manager.submit(two_goal_specs())
    assert [s.reused for s in again] == [True, True]
    assert [s.run_id for s in again] == [s.run_id for s in first]
    forced = manager.submit(two_goal_specs(), force=True)
    manager.wait([s.run_id for s in forced], timeout=60)
    assert not any(s.reused for s in forced)
    assert len(manager.runs("two-goal-gridworld")) == 4
    # same config and seed, same numbers
    old = manager.latest_snapshot(first[0].run_id)[1]["q"]
    new = manager.latest_snapshot(forced[0].run_id)[1]["q"]
    assert np.array_equal(old, new)


def test_a_running_run_is_reused_and_snapshots_stream_while_it_trains(manager):
    [submission] = manager.submit(pendulum_specs(12_288))
    events = []
    manager.subscribe(submission.run_id, events.append)
    [again] = manager.submit(pendulum_specs(12_288))
    assert again.reused and again.run_id == submission.run_id
    assert manager.wait([submission.run_id], timeout=120)[submission.run_id] == "done"
    kinds = [e["type"] for e in events]
    snapshots = [i for i, kind in enumerate(kinds) if kind == "snapshot"]
    assert len(snapshots) >= 3 and snapshots[0] < kinds.index("done")  # not only at the end
    first = next(e for e in events if e["type"] == "snapshot")
    assert "policy.0.weight" in first["arrays"]


def test_events_can_be_iterated_until_the_run_ends(manager):
    [run] = manager.submit(two_goal_specs(seeds=(3,), steps=2000))
    kinds = [event["type"] for event in manager.events(run.run_id, timeout=60)]
    assert kinds[-1] == "done" and "snapshot" in kinds
    # a finished run yields its final event at once
    assert [e["type"] for e in manager.events(run.run_id)] == ["done"]


def test_cancel_a_queued_and_a_running_run(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        [running] = manager.submit(pendulum_specs(1_000_000))
        [queued] = manager.submit(pendulum_specs(1_000_000, seeds=(1000,)))
        assert wait_for(lambda: manager.get(running.run_id)["step"] > 0)
        assert manager.get(queued.run_id)["status"] == "queued"
        manager.cancel(queued.run_id)
        manager.cancel(running.run_id)
        statuses = manager.wait([running.run_id, queued.run_id], timeout=30)
        assert statuses == {running.run_id: "cancelled", queued.run_id: "cancelled"}
        # the worker is free again
        done = manager.submit(two_goal_specs(seeds=(7,)))
        assert manager.wait([done[0].run_id], timeout=60)[done[0].run_id] == "done"


def test_cancel_through_the_store_from_another_process(manager, tmp_path):
    [run] = manager.submit(pendulum_specs(1_000_000))
    assert wait_for(lambda: manager.get(run.run_id)["status"] == "running")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "tl_core.cli",
            "runs",
            "cancel",
            run.run_id,
            "--store",
            str(tmp_path / "runs.sqlite"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert manager.wait([run.run_id], timeout=30)[run.run_id] == "cancelled"


def test_a_killed_worker_fails_its_run_and_the_manager_serves_the_others(manager):
    [victim] = manager.submit(pendulum_specs(1_000_000))
    started = threading.Event()
    pids = []

    def on_event(event):
        if event["type"] == "started":
            pids.append(event["pid"])
            started.set()

    manager.subscribe(victim.run_id, on_event)
    assert wait_for(lambda: manager.get(victim.run_id)["status"] == "running")
    pid = pids[0] if pids else manager.executor.worker_pids()[0]
    os.kill(pid, signal.SIGKILL)
    assert manager.wait([victim.run_id], timeout=30)[victim.run_id] == "failed"
    assert "killed by signal 9" in manager.get(victim.run_id)["error"]
    others = manager.submit(two_goal_specs(seeds=(5, 6)))
    statuses = manager.wait([s.run_id for s in others], timeout=60)
    assert set(statuses.values()) == {"done"}


def test_a_failed_ppo_run_resumes_from_its_last_checkpoint(manager):
    [run] = manager.submit(pendulum_specs(16_384))
    assert wait_for(lambda: manager.get(run.run_id)["checkpoint"] is not None, timeout=120)
    pid = manager.executor.worker_pids()
    for p in pid:
        os.kill(p, signal.SIGKILL)
    assert manager.wait([run.run_id], timeout=30)[run.run_id] == "failed"
    failed = manager.get(run.run_id)
    if failed["step"] >= 16_384:  # it had already finished its updates: nothing to test
        pytest.skip("the run finished before it was killed")
    manager.resume(run.run_id)
    assert manager.wait([run.run_id], timeout=120)[run.run_id] == "done"
    resumed = manager.get(run.run_id)
    assert resumed["attempts"] == 2 and resumed["metrics"]["steps"] == 16_384
    steps = [p["step"] for p in manager.curve(run.run_id)]
    assert steps == sorted(steps) and steps[-1] == 16_384


WRITER = r"""
import sys, time, numpy as np
from tl_core.runs import RunStore
from tl_core.runs.spec import RunSpec
store = RunStore(sys.argv[1])
big = {"q": np.random.default_rng(0).standard_normal((200, 200))}
i = 0
while True:
    spec = RunSpec("crash", "tabular", "standard", i, {"n": i})
    run_id = store.create_run(spec, "writer", 10)
    for step in range(10):
        store.add_curve_point(run_id, step, {"step": step, "return": float(step)})
        store.add_snapshot(run_id, step, big, retention=3)
    store.finish(run_id, "done", metrics={"return": float(i)})
    print(run_id, flush=True)
    i += 1
"""


def test_the_store_survives_its_writer_being_killed_mid_write(tmp_path):
    path = tmp_path / "crash.sqlite"
    RunStore(path).close()
    for attempt in range(5):
        writer = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True
        )
        finished = [writer.stdout.readline().strip() for _ in range(2)]
        time.sleep(0.05 + 0.07 * attempt)  # somewhere in the middle of a write
        writer.send_signal(signal.SIGKILL)
        writer.wait()
        store = RunStore(path)
        assert store.integrity_check() == "ok"
        for run_id in finished:
            run = store.get(run_id)
            assert run["status"] == "done" and run["metrics"] is not None
            assert len(store.curve(run_id)) == 10
            assert store.snapshot_steps(run_id) == [7, 8, 9]
        store.close()


def test_orphaned_runs_of_a_dead_process_are_failed_not_left_running(tmp_path):
    path = tmp_path / "runs.sqlite"
    store = RunStore(path)
    [spec] = two_goal_specs(seeds=(0,))
    run_id = store.create_run(spec, "localhost-that-is-not:999999999:dead", 300)
    import socket

    store._write(
        "UPDATE runs SET owner=?, status='running' WHERE id=?",
        (f"{socket.gethostname()}:999999999:dead", run_id),
    )
    store.close()
    with RunManager(path, workers=1) as manager:
        run = manager.get(run_id)
        assert run["status"] == "failed" and "interrupted" in run["error"]
        # and it is not reused: a new run trains
        [fresh] = manager.submit([spec])
        assert not fresh.reused


def test_marking_a_run_interrupted_never_overrides_its_end(tmp_path):
    # the manager's wait() may see a run active just before it finishes: it must stay done
    store = RunStore(tmp_path / "s.sqlite")
    [spec] = two_goal_specs(seeds=(0,))
    run_id = store.create_run(spec, "me", 10)
    store.finish(run_id, "done", metrics={"return": 1.0})
    assert store.fail_if_active(run_id, "interrupted") is False
    assert store.get(run_id)["status"] == "done" and store.get(run_id)["error"] is None
    other = store.create_run(spec, "me", 10)
    assert store.fail_if_active(other, "interrupted") is True
    assert store.get(other)["status"] == "failed"


def test_snapshot_retention_is_bounded(tmp_path):
    store = RunStore(tmp_path / "s.sqlite")
    [spec] = two_goal_specs(seeds=(0,))
    run_id = store.create_run(spec, "me", 10)
    for step in range(25):
        store.add_snapshot(run_id, step, {"x": np.arange(3) * step}, retention=4)
    assert store.snapshot_steps(run_id) == [21, 22, 23, 24]
    step, arrays = store.latest_snapshot(run_id)
    assert step == 24 and arrays["x"].tolist() == [0, 24, 48]


def tl(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "tl_core.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def tl_json(*args, timeout=300):
    out = tl(*args, timeout=timeout)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_cli_train_reports_run_ids_and_reuse(tmp_path):
    store = str(tmp_path / "runs.sqlite")
    args = (
        "train",
        "two-goal-gridworld",
        "--agent",
        "peb",
        "--seeds",
        "2",
        "--steps",
        "400",
        "--store",
        store,
        "--json",
    )
    first = tl_json(*args)
    second = tl_json(*args)
    assert first["reused"] is False and second["reused"] is True
    assert first["run_ids"] == second["run_ids"] and len(first["run_ids"]) == 2
    assert first["values"] == second["values"] and first["metrics"] == second["metrics"]
    forced = tl_json(*args, "--force")
    assert forced["reused"] is False and set(forced["run_ids"]).isdisjoint(first["run_ids"])


def test_cli_runs_list_show_export_delete(tmp_path):
    store = str(tmp_path / "runs.sqlite")
    trained = tl_json("train", "last-moment", "--seeds", "2", "--store", store, "--json")
    listed = tl_json("runs", "list", "--store", store, "--json")
    assert {r["id"] for r in listed} == set(trained["run_ids"])
    assert all({"id", "preset", "agent", "seed", "status"} <= set(r) for r in listed)
    assert {(r["preset"], r["agent"], r["status"]) for r in listed} == {
        ("last-moment", "standard", "done")
    }
    run_id = trained["run_ids"][0]
    shown = tl_json("runs", "show", run_id, "--store", store, "--json")
    assert shown["id"] == run_id and shown["config"]["time_limit"] == 3
    csv_text = tl("runs", "export", run_id, "--format", "csv", "--store", store).stdout
    header, *rows = csv_text.strip().splitlines()
    assert header.startswith("step,") and len(rows) == 20
    exported = tl_json("runs", "export", run_id, "--format", "json", "--store", store)
    assert len(exported["curve"]) == 20 and exported["run"]["id"] == run_id
    assert tl("runs", "delete", run_id, "--store", store).returncode == 0
    listed = tl_json("runs", "list", "--store", store, "--json")
    assert [r["id"] for r in listed] == [trained["run_ids"][1]]
    missing = tl("runs", "show", run_id, "--store", store)
    assert missing.returncode == 2 and "no run" in missing.stderr


def test_cli_sweep_lists_every_agent_and_seed(tmp_path):
    out = tl(
        "sweep",
        "two-goal-gridworld",
        "--agents",
        "standard,ta",
        "--seeds",
        "0,1000",
        "--steps",
        "200",
        "--store",
        str(tmp_path / "runs.sqlite"),
        "--json",
    )
    assert out.returncode == 0, out.stderr
    results = json.loads(out.stdout)
    assert sorted((r["agent"], r["seed"]) for r in results) == [
        ("standard", 0),
        ("standard", 1000),
        ("ta", 0),
        ("ta", 1000),
    ]
    assert all(r["status"] == "done" and "return" in r["metrics"] and r["run_id"] for r in results)


def test_sweep_on_ray_gives_the_local_executors_numbers(tmp_path):
    pytest.importorskip("ray")
    args = (
        "sweep",
        "two-goal-gridworld",
        "--agents",
        "standard,peb",
        "--seeds",
        "0,1000",
        "--steps",
        "300",
        "--json",
    )
    ppo_args = (
        "sweep",
        "inverted-pendulum",
        "--agents",
        "peb",
        "--seeds",
        "0,1000",
        "--steps",
        "2048",
        "--set",
        "eval_every=2048",
        "--set",
        "eval_episodes=1",
        "--set",
        "curve_eval_episodes=1",
        "--set",
        "rollout_steps=1024",
        "--json",
    )
    results = {}
    for executor in ("local", "ray"):
        store = str(tmp_path / f"{executor}.sqlite")
        extra = ("--executor", executor, "--workers", "2", "--store", store)
        tabular = tl(*args, *extra, timeout=600)
        ppo = tl(*ppo_args, *extra, timeout=600)
        assert tabular.returncode == 0 and ppo.returncode == 0, tabular.stderr + ppo.stderr
        results[executor] = json.loads(tabular.stdout) + json.loads(ppo.stdout)

    def numbers(rows):
        return sorted((r["agent"], r["seed"], r["metrics"]["return"]) for r in rows)

    assert numbers(results["local"]) == numbers(results["ray"])
    assert len(results["ray"]) == 6
    for rows in results.values():  # the two PPO seeds trained as one group on each executor
        ppo_rows = [r for r in rows if r["preset"] == "inverted-pendulum"]
        assert [r["metrics"]["group_size"] for r in ppo_rows] == [2, 2]


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "two-goal-gridworld", "--executor", "dask"], "invalid choice"),
        (["train", "two-goal-gridworld", "--workers", "0"], "--workers must be at least 1"),
        (["runs", "show", "nope", "--store", "/dev/null/runs.sqlite"], "cannot open the run store"),
        (["runs", "list", "--status", "sleeping"], "unknown status"),
        (["runs", "export", "x", "--format", "xml"], "invalid choice"),
        (["sweep", "two-goal-gridworld", "--agents", "standard,wizard"], "unknown agent"),
        (["sweep", "two-goal-gridworld", "--seeds", "0,,x"], "comma-separated"),
    ],
)
def test_runs_cli_bad_input(args, message, tmp_path):
    out = tl(*args)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr


def test_an_owner_tag_names_one_process_even_when_its_pid_is_reused():
    from tl_core.runs.store import owner_is_alive, this_process

    tag = this_process()
    assert owner_is_alive(tag)
    host, pid, started, random_part = tag.split(":")
    reused = f"{host}:{pid}:{int(started) - 1}:{random_part}"  # same pid, an earlier process
    assert not owner_is_alive(reused)
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert not owner_is_alive(f"{host}:{child.pid}:{started}:{random_part}")
    assert owner_is_alive(f"{host}:{pid}:{random_part}")  # tags written before start times
    assert owner_is_alive(f"another-host:{child.pid}:{started}:{random_part}")  # cannot tell


def test_writes_made_atomically_all_happen_or_none_do(tmp_path):
    from tl_core.runs.spec import RunSpec

    store = RunStore(tmp_path / "runs.sqlite")
    spec = RunSpec("atomic", "tabular", "standard", 0, {"n": 0})
    with pytest.raises(RuntimeError, match="killed half way"), store.atomically():
        run_id = store.create_run(spec, "importer", 10)
        store.add_curve_point(run_id, 1, {"step": 1, "return": 1.0})
        raise RuntimeError("killed half way")
    assert store.list() == [] and store.curve(run_id) == []
    with store.atomically():
        run_id = store.create_run(spec, "importer", 10)
        store.add_curve_point(run_id, 1, {"step": 1, "return": 1.0})
        store.finish(run_id, "done", metrics={"return": 1.0})
    assert [run["status"] for run in store.list()] == ["done"] and len(store.curve(run_id)) == 1
    store.close()

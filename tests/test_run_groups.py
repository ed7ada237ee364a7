"""PPO seed groups through the run manager: several seeds of one config in one task, each its
own run in the store (reused by key, cancelled on its own), with the numbers it gets alone."""

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from tests.test_runs import wait_for
from tl_core.checkpoints import load_checkpoint
from tl_core.presets import get_preset, resolve
from tl_core.runs import RunManager, RunManagerError, specs_for
from tl_core.runs.manager import DEFAULT_GROUP_SIZE
from tl_core.time_limits import Switches

PRESET = "inverted-pendulum-values"
SEEDS = (0, 1000, 2000)
# what a curve point and the final metrics hold that does not depend on the machine's speed
CURVE_NUMBERS = ("step", "return", "discounted_return", "length", "training_return")
METRIC_NUMBERS = ("return", "return_std", "discounted_return", "length", "steps", "updates")


def tiny_specs(seeds=SEEDS, steps=2048, agent="standard"):
    settings = [
        f"steps={steps}",
        "eval_every=1024",
        "rollout_steps=512",
        "curve_eval_episodes=1",
        "eval_episodes=1",
    ]
    config, _ = resolve(get_preset(PRESET), settings)
    return specs_for(PRESET, "ppo", config, Switches.parse(agent), seeds)


class StartedPids:
    """The worker pid each run reported when it started."""

    def __init__(self, manager, run_ids):
        self.pids: dict[str, int] = {}
        self._lock = threading.Lock()
        for run_id in run_ids:
            manager.subscribe(run_id, self._on_event)

    def _on_event(self, event):
        if event["type"] == "started":
            with self._lock:
                self.pids[event["run_id"]] = event["pid"]


def test_three_seeds_train_as_one_task_each_its_own_run_and_are_reused(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=2) as manager:
        submissions = manager.submit(tiny_specs())
        run_ids = [s.run_id for s in submissions]
        started = StartedPids(manager, run_ids)
        assert manager.wait(run_ids, timeout=120) == dict.fromkeys(run_ids, "done")
        assert set(started.pids) == set(run_ids)
        assert len(set(started.pids.values())) == 1  # one worker trained all three
        for run_id, seed in zip(run_ids, SEEDS, strict=True):
            run = manager.get(run_id)
            assert run["seed"] == seed and run["metrics"]["group_size"] == 3
            assert run["metrics"]["steps"] == 2048
            assert [p["step"] for p in manager.curve(run_id)] == [1024, 2048]
            checkpoint = Path(run["checkpoint"])
            assert checkpoint.parent == manager.store.checkpoint_dir(run_id)
            assert load_checkpoint(checkpoint)["seed"] == seed
            assert "policy.0.weight" in manager.latest_snapshot(run_id)[1]
        again = manager.submit(tiny_specs())
        assert [s.reused for s in again] == [True] * 3
        assert [s.run_id for s in again] == run_ids


def test_a_seed_gets_the_same_numbers_alone_and_in_a_group(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        [alone] = manager.submit(tiny_specs(seeds=(1000,), steps=3072))
        group = manager.submit(tiny_specs(steps=3072), force=True)
        run_ids = [alone.run_id] + [s.run_id for s in group]
        assert set(manager.wait(run_ids, timeout=120).values()) == {"done"}
        member = group[SEEDS.index(1000)].run_id
        assert manager.get(alone.run_id)["metrics"]["group_size"] == 1
        assert manager.get(member)["metrics"]["group_size"] == 3

        def numbers(run_id):
            curve = [[p[key] for key in CURVE_NUMBERS] for p in manager.curve(run_id)]
            metrics = manager.get(run_id)["metrics"]
            return curve, [metrics[key] for key in METRIC_NUMBERS]

        assert len(numbers(member)[0]) == 3
        assert numbers(alone.run_id) == numbers(member)


def test_cancelling_one_member_of_a_running_group_leaves_the_others_to_finish(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        run_ids = [s.run_id for s in manager.submit(tiny_specs(steps=8192))]
        victim = run_ids[1]
        assert wait_for(lambda: manager.get(victim)["step"] > 0, timeout=60)
        assert manager.cancel(victim)
        statuses = manager.wait(run_ids, timeout=120)
        assert statuses == {run_ids[0]: "done", victim: "cancelled", run_ids[2]: "done"}
        assert manager.get(victim)["step"] < 8192 and manager.get(victim)["metrics"] is None
        for run_id in (run_ids[0], run_ids[2]):
            assert manager.get(run_id)["metrics"]["steps"] == 8192


def test_cancelling_every_member_ends_the_task_and_frees_the_worker(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        run_ids = [s.run_id for s in manager.submit(tiny_specs(steps=1_000_000))]
        assert wait_for(lambda: manager.get(run_ids[0])["step"] > 0, timeout=60)
        for run_id in run_ids:
            manager.cancel(run_id)
        assert manager.wait(run_ids, timeout=30) == dict.fromkeys(run_ids, "cancelled")
        [next_run] = manager.submit(tiny_specs(seeds=(7,), steps=512))
        assert manager.wait([next_run.run_id], timeout=60)[next_run.run_id] == "done"


def test_a_queued_group_loses_only_its_cancelled_member(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        [busy] = manager.submit(tiny_specs(seeds=(5,), steps=1_000_000))
        queued = [s.run_id for s in manager.submit(tiny_specs(seeds=(0, 1000), steps=1024))]
        assert wait_for(lambda: manager.get(busy.run_id)["step"] > 0, timeout=60)
        assert manager.cancel(queued[0])
        assert manager.wait([queued[0]], timeout=5)[queued[0]] == "cancelled"
        assert manager.cancel(busy.run_id)
        assert manager.wait([busy.run_id, queued[1]], timeout=60) == {
            busy.run_id: "cancelled",
            queued[1]: "done",
        }
        assert manager.get(queued[1])["metrics"]["group_size"] == 1


def test_a_group_size_of_two_makes_two_tasks_of_three_seeds(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=2, group_size=2) as manager:
        run_ids = [s.run_id for s in manager.submit(tiny_specs(steps=1024))]
        started = StartedPids(manager, run_ids)
        assert set(manager.wait(run_ids, timeout=120).values()) == {"done"}
        sizes = [manager.get(run_id)["metrics"]["group_size"] for run_id in run_ids]
        assert sizes == [2, 2, 1]  # chunked in the order submitted
        pids = [started.pids[run_id] for run_id in run_ids]
        assert pids[0] == pids[1] != pids[2]  # two workers, one task each


def test_the_group_size_is_checked(tmp_path):
    with pytest.raises(RunManagerError, match="group_size must be at least 1"):
        RunManager(tmp_path / "runs.sqlite", group_size=-1)
    with RunManager(tmp_path / "runs.sqlite", workers=1, group_size=0) as manager:
        assert manager.group_size == DEFAULT_GROUP_SIZE == 10


def test_a_killed_group_fails_every_member_and_each_resumes_alone(tmp_path):
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        run_ids = [s.run_id for s in manager.submit(tiny_specs(seeds=(0, 1000), steps=4096))]
        started = StartedPids(manager, run_ids)
        assert wait_for(lambda: all(manager.get(r)["checkpoint"] for r in run_ids), timeout=60)
        os.kill(started.pids[run_ids[0]], signal.SIGKILL)
        assert manager.wait(run_ids, timeout=30) == dict.fromkeys(run_ids, "failed")
        assert all("killed by signal 9" in manager.get(r)["error"] for r in run_ids)
        if manager.get(run_ids[1])["step"] >= 4096:
            pytest.skip("the group finished its updates before it was killed")
        manager.resume(run_ids[1])
        assert manager.wait([run_ids[1]], timeout=60)[run_ids[1]] == "done"
        resumed = manager.get(run_ids[1])
        assert resumed["attempts"] == 2 and resumed["metrics"]["steps"] == 4096
        assert resumed["metrics"]["group_size"] == 1
        assert manager.get(run_ids[0])["status"] == "failed"


def test_cancelling_one_member_of_a_group_on_ray(tmp_path):
    ray = pytest.importorskip("ray")
    try:
        with RunManager(tmp_path / "runs.sqlite", executor="ray", workers=2) as manager:
            run_ids = [s.run_id for s in manager.submit(tiny_specs(steps=8192))]
            victim = run_ids[0]
            assert wait_for(lambda: manager.get(victim)["step"] > 0, timeout=120)
            assert manager.cancel(victim)
            statuses = manager.wait(run_ids, timeout=180)
            assert statuses == {victim: "cancelled", run_ids[1]: "done", run_ids[2]: "done"}
            assert manager.get(run_ids[1])["metrics"]["group_size"] == 3
    finally:
        ray.shutdown()


def tl(*args):
    return subprocess.run(
        [sys.executable, "-m", "tl_core.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_cli_train_trains_the_seeds_as_one_group_and_reports_each(tmp_path):
    out = tl(
        "train",
        PRESET,
        "--seeds",
        "3",
        "--set",
        "steps=2048",
        "--set",
        "eval_every=1024",
        "--set",
        "rollout_steps=512",
        "--set",
        "curve_eval_episodes=1",
        "--set",
        "eval_episodes=1",
        "--store",
        str(tmp_path / "runs.sqlite"),
        "--json",
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    runs = result["runs"]
    assert [run["seed"] for run in runs] == result["seeds"] and len(runs) == 3
    for run in runs:
        assert run["metrics"]["group_size"] == 3 and run["metrics"]["steps"] == 2048
        assert run["curve"]["step"] == [1024, 2048] and len(run["curve"]["return"]) == 2


@pytest.mark.parametrize(
    "value, message",
    [
        ("0", "--group-size must be at least 1"),
        ("x", "invalid int value"),
        ("1025", "--group-size must be at most 1024"),
    ],
)
@pytest.mark.parametrize("command", ["train", "sweep"])
def test_a_bad_group_size_is_one_line_on_stderr_and_exit_code_2(command, value, message, tmp_path):
    out = tl(command, PRESET, "--group-size", value, "--store", str(tmp_path / "runs.sqlite"))
    assert out.returncode == 2 and out.stdout == ""
    assert message in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1

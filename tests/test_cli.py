"""The `tl` command's contract: JSON keys other tools rely on, and clear errors for bad input."""

import json
import subprocess
import sys

import pytest


def tl(*args, check=True):
    completed = subprocess.run(
        [sys.executable, "-m", "tl_core.cli", *args], capture_output=True, text=True, timeout=300
    )
    if check:
        assert completed.returncode == 0, completed.stderr
    return completed


def tl_json(*args):
    return json.loads(tl(*args, "--json").stdout)


def test_solve_last_moment_time_unaware_is_a_coin_flip_at_t2():
    result = tl_json("solve", "tl/LastMoment-v0", "--T", "2", "--objective", "time-unaware")
    assert result["env"] == "tl/LastMoment-v0" and result["objective"] == "time-unaware"
    assert result["p_jump_by_remaining"] == {"1": 0.5, "2": 0.5}
    assert result["metrics"]["return"] == pytest.approx(0.25)
    assert result["config"]["time_limit"] == 2 and result["config"]["gamma"] == 1.0


def test_solve_last_moment_time_limited_jumps_at_the_last_step():
    result = tl_json("solve", "tl/LastMoment-v0", "--T", "4")
    assert result["p_jump_by_remaining"] == {"1": 1.0, "2": 0.0, "3": 0.0, "4": 0.0}


def test_solve_two_goal_gives_grids_row_zero_at_the_top():
    result = tl_json("solve", "tl/TwoGoalGridworld-v0", "--objective", "time-unaware")
    values, policy = result["values"], result["policy"]
    assert len(values) == 5 and all(len(row) == 5 for row in values)
    assert values[0][4] == 0.0 and values[4][0] == 0.0  # goals as 0
    assert policy[0][4] is None and policy[4][0] is None
    assert values[0][3] == pytest.approx(49) and values[3][0] == pytest.approx(19)
    assert policy[0][3] == "right" and policy[4][1] == "left"
    assert set(result) >= {"env", "objective", "config", "metrics", "values", "policy"}


def test_solve_time_limited_gives_values_by_remaining_time():
    result = tl_json("solve", "tl/TwoGoalGridworld-v0", "--T", "3", "--gamma", "0.99")
    assert sorted(result["values_by_remaining"]) == ["1", "2", "3"]
    assert result["policy_by_remaining"]["1"][2][2] == "stay"
    assert result["values"] == result["values_by_remaining"]["3"]


def test_solve_takes_environment_options():
    result = tl_json("solve", "tl/TwoGoalGridworld-v0", "--set", "rows=3", "--set", "cols=4")
    assert len(result["values"]) == 3 and len(result["values"][0]) == 4


def test_train_two_goal_ta_has_every_key_of_the_contract():
    result = tl_json(
        "train", "two-goal-gridworld", "--agent", "ta", "--seeds", "2", "--set", "steps=300"
    )
    assert result["preset"] == "two-goal-gridworld" and result["agent"] == "ta"
    assert result["seeds"] == [0, 1000]
    assert result["config"]["steps"] == 300 and result["config"]["time_aware"] is True
    assert result["config"]["gamma"] == 0.99 and result["config"]["time_limit"] == 3
    assert "return" in result["metrics"]
    assert sorted(result["values_by_remaining"]) == ["1", "2", "3"]
    assert sorted(result["policy_by_remaining"]) == ["1", "2", "3"]
    assert result["policy"][0][3] == "right" and result["values"][0][4] == 0.0


def test_train_last_moment_standard_has_one_probability_for_every_remaining_time():
    result = tl_json("train", "last-moment", "--seed-list", "3,4", "--T", "2")
    p = result["p_jump_by_remaining"]
    assert sorted(p) == ["1", "2"] and p["1"] == p["2"]
    assert result["seeds"] == [3, 4]


def test_train_readable_text_without_json():
    out = tl("train", "two-goal-gridworld", "--seeds", "1", "--set", "steps=100").stdout
    assert "two-goal-gridworld (standard)" in out and "expected return of the policy" in out
    assert out.count("\n") >= 6  # a 5x5 grid of values and arrows


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "no-such-preset"], "unknown preset"),
        (["solve", "tl/NoSuchEnv-v0"], "unknown environment"),
        (["solve", "tl/LastMoment-v0", "--T", "0"], "T must be at least 1"),
        (["solve", "tl/LastMoment-v0", "--gamma", "1.5"], "gamma must be in [0, 1]"),
        (["solve", "tl/LastMoment-v0", "--gamma", "nan"], "finite number"),
        (["solve", "tl/LastMoment-v0", "--objective", "time-unlimited"], "gamma < 1"),
        (["solve", "CartPole-v1"], "not a tabular environment"),
        (["solve", "tl/TwoGoalGridworld-v0", "--set", "rows=1"], "at least 2x2"),
        (["solve", "tl/TwoGoalGridworld-v0", "--set", "depth=3"], "unknown option"),
        (["train", "two-goal-gridworld", "--set", "nonsense=1"], "unknown --set key"),
        (["train", "two-goal-gridworld", "--set", "steps=many"], "steps expects int"),
        (["train", "two-goal-gridworld", "--set", "gamma=2"], "gamma must be in [0, 1]"),
        (["train", "two-goal-gridworld", "--set", "steps"], "key=value"),
        (["train", "two-goal-gridworld", "--T", "0"], "time_limit must be at least 1"),
        (["train", "two-goal-gridworld", "--agent", "clever"], "unknown agent"),
        (["train", "two-goal-gridworld", "--seeds", "0"], "--seeds must be at least 1"),
        (["train", "two-goal-gridworld", "--seed-list", "1,x"], "comma-separated"),
        (["train", "two-goal-gridworld", "--seeds", "2", "--seed-list", "1"], "not both"),
        (["train", "two-goal-gridworld", "--set", "behaviour=greedy"], "behaviour must be"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_on_stderr_and_exit_code_2(args, message):
    completed = tl(*args, check=False)
    assert completed.returncode == 2
    assert message in completed.stderr
    assert "Traceback" not in completed.stderr
    assert len(completed.stderr.strip().splitlines()) == 1
    assert completed.stdout == ""


def test_sigterm_stops_training_as_ctrl_c_does_and_leaves_the_run_resumable(tmp_path):
    """A session that ends kills its commands with SIGTERM: the manager closes, and the run
    in progress is marked interrupted (failed, with its checkpoints), not left "running"."""
    import signal
    import time

    from tl_core.runs import RunStore

    store = tmp_path / "runs.sqlite"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tl_core.cli",
            "train",
            "hopper",
            "--steps",
            "400000",
            "--seed-list",
            "0",
            "--store",
            str(store),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            runs = RunStore(store).list() if store.exists() else []
            if runs and runs[0]["status"] == "running" and runs[0]["step"] > 0:
                break
            time.sleep(0.5)
        else:
            raise AssertionError("the run never started")
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 130 and "interrupted" in stderr
    [run] = RunStore(store).list()
    assert run["status"] == "failed" and "interrupted" in run["error"]

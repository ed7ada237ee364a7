"""The Train button's estimate: from the speed of stored runs, erring slow where it guesses."""

from __future__ import annotations

import pytest

from app.estimates import training_estimate
from tl_core.runs import RunSpec


def stored(env_id: str, group_size: int, steps: int, seconds: float) -> dict:
    """A finished PPO run as the store lists it."""
    return {
        "kind": "ppo",
        "status": "done",
        "config": {"env_id": env_id},
        "metrics": {"steps": steps, "seconds": seconds, "group_size": group_size},
    }


def group(env_id: str, seeds: int, steps: int) -> list[RunSpec]:
    return [
        RunSpec("x", "ppo", "ta", seed, {"env_id": env_id, "steps": steps})
        for seed in range(0, 1000 * seeds, 1000)
    ]


def test_runs_like_the_stored_ones_take_as_long_and_workers_share_the_groups():
    rows = [stored("Hopper-v5", 1, 1_000_000, 500.0), stored("Hopper-v5", 1, 1_000_000, 300.0)]
    one = training_estimate(rows, [group("Hopper-v5", 1, 800_000)], workers=2)
    assert one.seconds == pytest.approx(300.0)  # at the median of 2000 and 3333 steps/s
    two = training_estimate(rows, [group("Hopper-v5", 1, 800_000)] * 2, workers=2)
    three = training_estimate(rows, [group("Hopper-v5", 1, 800_000)] * 3, workers=2)
    assert two.seconds == one.seconds and three.seconds == 2 * one.seconds
    assert "2 stored Hopper-v5 runs" in one.basis and "Hopper step" not in one.basis


def test_another_environment_is_priced_by_its_step_cost():
    rows = [stored("Hopper-v5", 1, 1_000_000, 400.0)]  # 2500 steps/s
    hopper = training_estimate(rows, [group("Walker2d-v5", 1, 1_000_000)], workers=1)
    ant = training_estimate(rows, [group("Ant-v5", 1, 1_000_000)], workers=1)
    assert hopper.seconds == pytest.approx(400.0)
    assert ant.seconds == pytest.approx(3 * 400.0)
    assert "none of Ant-v5 is stored" in ant.basis
    assert "a step of Ant-v5 taken as 3 Hopper steps" in ant.basis
    back = training_estimate(
        [stored("Ant-v5", 1, 1_000_000, 1200.0)], [group("Hopper-v5", 1, 10**6)], 1
    )
    assert back.seconds == pytest.approx(400.0)  # and an Ant run's speed, the other way


def test_a_larger_group_than_any_stored_one_is_not_taken_to_run_as_fast_per_run():
    rows = [stored("Hopper-v5", 2, 1_000_000, 400.0)]  # 2500 steps/s a run, in pairs
    ten = training_estimate(rows, [group("Hopper-v5", 10, 1_000_000)], workers=1)
    one = training_estimate(rows, [group("Hopper-v5", 1, 1_000_000)], workers=1)
    assert ten.seconds == pytest.approx(5 * 400.0)  # the worker's 5000 steps/s over 10 runs
    assert one.seconds == pytest.approx(400.0)  # a lone run: no faster than one of a pair
    assert "a group of 10 taken to share its worker's steps/s" in ten.basis


def test_nothing_stored_to_measure_gives_no_estimate():
    tabular = {**stored("Hopper-v5", 1, 10, 1.0), "kind": "tabular"}
    assert training_estimate([tabular], [group("Hopper-v5", 1, 10)], workers=1) is None
    assert training_estimate([], [group("Hopper-v5", 1, 10)], workers=1) is None

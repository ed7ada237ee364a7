"""Tabular REINFORCE against the exact best policies it can represent (section 2.1)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import tl_core  # noqa: F401
from tl_core import exact
from tl_core.agents.reinforce import VectorReinforce, returns_to_go
from tl_core.envs.last_moment import JUMP, STATE_A
from tl_core.presets import PAPER_SEEDS, get_preset, resolve
from tl_core.runs.spec import key_config, specs_for
from tl_core.time_limits import PEB, STANDARD, TIME_AWARE
from tl_core.train_tabular import train_tabular

LAST_MOMENT = gym.make("tl/LastMoment-v0").unwrapped.model
TWO_GOAL = gym.make("tl/TwoGoalGridworld-v0").unwrapped.model


def trained(name, switches=STANDARD, seeds=PAPER_SEEDS, **overrides):
    config, _ = resolve(get_preset(name), [f"{k}={v}" for k, v in overrides.items()])
    model = gym.make(config.env_id).unwrapped.model
    learner = VectorReinforce(model, switches.apply(config), seeds)
    learner.run(config.steps)
    return learner


def test_time_unaware_reinforce_jumps_half_of_the_time_at_t2():
    # J(p) = p (1 - p) at T=2: flat at its top, so the gradient that pulls p to 0.5 is weak
    # near it; 0.04 is four times the largest miss of the ten seeds, and costs at most
    # 0.04^2 = 0.0016 of return.
    learner = trained("last-moment-reinforce", time_limit=2)
    p_jump = learner.policy()[:, STATE_A, JUMP]
    optimum = exact.last_moment_time_unaware_optimum(LAST_MOMENT, 2, 1.0)
    assert optimum.p_jump == pytest.approx(0.5)
    np.testing.assert_allclose(p_jump, optimum.p_jump, atol=0.04)
    np.testing.assert_allclose(learner.evaluate(), optimum.value, atol=0.0016)


def test_time_unaware_reinforce_learns_not_to_jump_at_t3():
    learner = trained("last-moment-reinforce", time_limit=3, steps=100)
    early = learner.policy()[:, STATE_A, JUMP]
    learner.run(300)
    late = learner.policy()[:, STATE_A, JUMP]
    assert np.all(late < early) and np.all(late < 0.1)  # from 0.5, towards never
    assert np.all(learner.policy()[:, STATE_A].argmax(-1) != JUMP)
    best = exact.last_moment_time_unaware_optimum(LAST_MOMENT, 3, 1.0)
    assert best.p_jump == 0.0
    np.testing.assert_allclose(learner.evaluate(), best.value, atol=0.02)


@pytest.mark.parametrize("time_limit", [2, 3, 5])
def test_time_aware_reinforce_jumps_at_the_last_step_only(time_limit):
    learner = trained("last-moment-reinforce", TIME_AWARE, time_limit=time_limit)
    p_jump = learner.policy()[:, 1:, STATE_A, JUMP]  # remaining time 1..T
    assert np.all(p_jump[:, 0] > 0.9)
    assert np.all(p_jump[:, 1:] < 0.1)
    optimum = exact.backward_induction(LAST_MOMENT, time_limit, 1.0)[time_limit].max(-1)
    np.testing.assert_allclose(learner.evaluate(), optimum @ LAST_MOMENT.start, atol=0.1)


def test_two_goal_reinforce_approaches_the_best_stationary_policy():
    learner = trained("two-goal-gridworld-reinforce", seeds=(0, 1000, 2000))
    best = exact.best_stationary_policy(TWO_GOAL, 3, 0.99)
    returns = learner.evaluate()
    assert np.all(returns <= best.value + 1e-9)  # no stationary policy does better
    np.testing.assert_allclose(returns, best.value, atol=0.1)
    greedy_fixed_point = exact.greedy(
        exact.time_unaware_fixed_point(TWO_GOAL, exact.uniform_policy(TWO_GOAL), 3, 0.99)
    )
    leaky = exact.evaluate_policy(TWO_GOAL, greedy_fixed_point, 3, 0.99, time_aware=False)
    assert np.all(returns > exact.start_value(TWO_GOAL, leaky[3]) + 3.0)


def test_same_config_and_seed_give_the_same_numbers_alone_or_together():
    together = trained("last-moment-reinforce", seeds=(0, 7), steps=30)
    alone = trained("last-moment-reinforce", seeds=(7,), steps=30)
    np.testing.assert_array_equal(together.preferences[1], alone.preferences[0])
    config = get_preset("two-goal-gridworld-reinforce").config
    first, second = (train_tabular(dataclasses.replace(config, steps=20), [3]) for _ in range(2))
    assert first["metrics"]["return"] == second["metrics"]["return"]
    assert first["q"] == second["q"]


def test_train_tabular_reports_reinforce_policies_and_probabilities():
    config = get_preset("last-moment-reinforce").config
    result = train_tabular(dataclasses.replace(config, time_limit=2), [0, 1000])
    assert result["algorithm"] == "reinforce"
    p_jump = result["p_jump_by_remaining"]
    assert set(p_jump) == {"1", "2"} and abs(p_jump["1"] - 0.5) < 0.04
    assert result["curve"]["return"][-1] == pytest.approx(0.25, abs=0.002)


def test_reinforce_has_no_peb_and_its_runs_have_their_own_keys():
    config = get_preset("last-moment-reinforce").config
    with pytest.raises(ValueError, match="PEB"):
        PEB.apply(config)
    qlearning = dataclasses.replace(config, algorithm="qlearning")
    key = specs_for("x", "tabular", config, STANDARD, [0])[0].key
    assert key != specs_for("x", "tabular", qlearning, STANDARD, [0])[0].key
    # the Q-learning key leaves the default algorithm out: stored runs keep theirs
    assert "algorithm" not in key_config(
        specs_for("x", "tabular", qlearning, STANDARD, [0])[0].config
    )


def test_returns_to_go_stop_at_the_end_of_the_episode():
    rewards = np.array([[1.0], [0.0], [2.0]])
    np.testing.assert_allclose(returns_to_go(rewards, 0.5), [[1.5], [1.0], [2.0]])

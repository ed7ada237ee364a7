"""The best stochastic time-unaware policy and the behaviour-dependent fixed point (exact.py)."""

import gymnasium as gym
import numpy as np
import pytest

import tl_core  # noqa: F401
from tl_core import exact

LAST_MOMENT = gym.make("tl/LastMoment-v0").unwrapped.model
TWO_GOAL = gym.make("tl/TwoGoalGridworld-v0").unwrapped.model


def start_return(model, policy, time_limit, gamma):
    values = exact.evaluate_policy(model, policy, time_limit, gamma, time_aware=False)
    return float(exact.start_value(model, values[time_limit]))


@pytest.mark.parametrize("time_limit", [1, 2, 3, 4])
def test_best_stationary_policy_agrees_with_the_last_moment_grid_search(time_limit):
    found = exact.best_stationary_policy(LAST_MOMENT, time_limit, 1.0)
    searched = exact.last_moment_time_unaware_optimum(LAST_MOMENT, time_limit, 1.0)
    from tl_core.envs.last_moment import JUMP, STATE_A

    assert found.policy[STATE_A, JUMP] == pytest.approx(searched.p_jump, abs=1e-3)
    assert found.value == pytest.approx(searched.value, abs=1e-6)


def test_the_policy_gradient_is_the_derivative_of_the_return():
    rng = np.random.default_rng(0)
    preferences = rng.normal(size=(TWO_GOAL.n_states, TWO_GOAL.n_actions))

    def objective(theta):
        policy = np.exp(theta) / np.exp(theta).sum(-1, keepdims=True)
        return start_return(TWO_GOAL, policy, 3, 0.99), policy

    _, policy = objective(preferences)
    advantage, rho, _ = exact.stationary_policy_gradient(TWO_GOAL, policy, 3, 0.99)
    analytic = rho[:, None] * policy * advantage
    numeric = np.zeros_like(preferences)
    for index in np.ndindex(preferences.shape):
        bump = np.zeros_like(preferences)
        bump[index] = 1e-6
        numeric[index] = (
            objective(preferences + bump)[0] - objective(preferences - bump)[0]
        ) / 2e-6
    np.testing.assert_allclose(analytic, numeric, atol=1e-6)


def test_no_sampled_stationary_policy_beats_the_two_goal_optimum():
    best = exact.best_stationary_policy(TWO_GOAL, 3, 0.99)
    time_aware = exact.backward_induction(TWO_GOAL, 3, 0.99)[3].max(-1)
    assert best.value <= exact.start_value(TWO_GOAL, time_aware) + 1e-9
    rng = np.random.default_rng(1)
    shape = (TWO_GOAL.n_states, TWO_GOAL.n_actions)
    for _ in range(300):
        deterministic = np.eye(TWO_GOAL.n_actions)[rng.integers(0, TWO_GOAL.n_actions, shape[0])]
        mixed = rng.dirichlet(np.ones(TWO_GOAL.n_actions), shape[0])
        for policy in (deterministic, mixed):
            assert start_return(TWO_GOAL, policy, 3, 0.99) <= best.value + 1e-9
    leaky = exact.greedy(
        exact.time_unaware_fixed_point(TWO_GOAL, exact.uniform_policy(TWO_GOAL), 3, 0.99)
    )
    assert best.value > start_return(TWO_GOAL, leaky, 3, 0.99)


def test_random_behaviour_is_epsilon_one():
    uniform = exact.time_unaware_fixed_point(TWO_GOAL, exact.uniform_policy(TWO_GOAL), 3, 0.99)
    found = exact.epsilon_greedy_fixed_point(TWO_GOAL, 3, 0.99, 1.0)
    np.testing.assert_allclose(found.q, uniform, atol=1e-9)


@pytest.mark.parametrize("epsilon", [0.0, 0.3, 0.7])
def test_the_fixed_point_follows_the_behaviour_it_is_learned_under(epsilon):
    around = exact.time_unaware_fixed_point(TWO_GOAL, exact.uniform_policy(TWO_GOAL), 3, 0.99)
    found = exact.epsilon_greedy_fixed_point(TWO_GOAL, 3, 0.99, epsilon)
    expected_behaviour = epsilon / TWO_GOAL.n_actions + (1 - epsilon) * exact.greedy(around)
    np.testing.assert_allclose(found.behaviour, expected_behaviour)
    # Q = R + gamma * P(not last | s) * P max Q, with the chance perceived under that behaviour
    chance = exact.perceived_continuation(TWO_GOAL, found.behaviour, 3)
    going_on = TWO_GOAL.transitions * ~TWO_GOAL.terminal[None, None, :] * chance[:, None, None]
    bellman = TWO_GOAL.expected_rewards + 0.99 * going_on @ found.q.max(-1)
    np.testing.assert_allclose(found.q, bellman, atol=1e-8)
    assert np.abs(found.q - around).max() > 1.0  # the perceived termination moved it

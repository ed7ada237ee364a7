"""The dynamic-programming ground truth, checked against enumeration, simulation and the paper."""

import itertools

import gymnasium as gym
import numpy as np
import pytest

import tl_core  # noqa: F401
from tl_core import exact


def model_of(env_id, **kwargs):
    return gym.make(env_id, **kwargs).unwrapped.model


LAST_MOMENT = model_of("tl/LastMoment-v0")
TWO_GOAL = model_of("tl/TwoGoalGridworld-v0")
QUEUE = model_of("tl/QueueOfCars-v0")


@pytest.mark.parametrize("time_limit", [1, 2, 3, 4])
def test_backward_induction_equals_the_best_of_all_time_dependent_plans(time_limit):
    # Last Moment from A: enumerate every deterministic plan (an action per remaining time).
    q = exact.backward_induction(LAST_MOMENT, time_limit, 1.0)
    best = -np.inf
    for plan in itertools.product([0, 1], repeat=time_limit):
        state, total = 0, 0.0
        for action in plan:
            nxt = int(LAST_MOMENT.transitions[state, action].argmax())
            total += LAST_MOMENT.rewards[state, action, nxt]
            state = nxt
        best = max(best, total)
    assert q[time_limit, 0].max() == best == 1.0
    # Time-aware optimum: stay while more than one step is left, jump at the last one.
    assert [int(q[tau, 0].argmax()) for tau in range(1, time_limit + 1)] == [1] + [0] * (
        time_limit - 1
    )


def test_evaluating_the_backward_induction_policy_gives_its_values():
    q = exact.backward_induction(QUEUE, 15, 0.99)
    values = exact.evaluate_policy(QUEUE, exact.greedy(q), 15, 0.99, time_aware=True)
    assert np.allclose(values, q.max(-1))


def test_evaluate_policy_matches_monte_carlo():
    rng = np.random.default_rng(0)
    policy = rng.dirichlet(np.ones(2), size=QUEUE.n_states)
    exact_value = exact.start_value(
        QUEUE, exact.evaluate_policy(QUEUE, policy, 15, 1.0, time_aware=False)[15]
    )
    env = gym.make("tl/QueueOfCars-v0")
    total = 0.0
    episodes = 4000
    for episode in range(episodes):
        state, _ = env.reset(seed=episode)
        done = False
        while not done:
            action = rng.choice(2, p=policy[state])
            state, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
    assert abs(total / episodes - exact_value) < 0.02


def test_value_iteration_on_the_two_goal_gridworld():
    q = exact.value_iteration(TWO_GOAL, 0.99)
    v = q.max(-1).reshape(5, 5)
    assert v[0, 3] == pytest.approx(49.0) and v[1, 4] == pytest.approx(49.0)
    # Every cell prefers the far 50 goal: 49 discounted by the extra steps, minus their costs.
    assert v[3, 0] == pytest.approx(
        -1 - 0.99 - 0.99**2 - 0.99**3 - 0.99**4 - 0.99**5 - 0.99**6 + 0.99**6 * 50
    )


def test_value_iteration_reports_an_unbounded_undiscounted_objective():
    with pytest.raises(exact.NotConverged, match="gamma < 1"):
        exact.value_iteration(LAST_MOMENT, 1.0, max_iterations=10_000)


def test_the_time_unaware_fixed_point_is_the_papers_value_leakage():
    behaviour = exact.uniform_policy(TWO_GOAL)
    q = exact.time_unaware_fixed_point(TWO_GOAL, behaviour, 3, 0.99)
    v = q.max(-1).reshape(5, 5)
    # Section 2.2: the greedy values beside the goals converge to 49 and 19.
    assert v[0, 3] == pytest.approx(49.0) and v[1, 4] == pytest.approx(49.0)
    assert v[3, 0] == pytest.approx(19.0) and v[4, 1] == pytest.approx(19.0)
    # Elsewhere, v(s) = c(s) (-1 + gamma max_s' v(s')) + (1 - c(s)) (-1), where c(s) is the
    # perceived chance that a step is not the last one (the paper's 2/3).
    c = exact.perceived_continuation(TWO_GOAL, behaviour, 3).reshape(5, 5)
    open_cells = ~TWO_GOAL.terminal.reshape(5, 5)
    assert np.all((c[open_cells] > 0.6) & (c[open_cells] < 0.75))
    for r, col in [(2, 2), (1, 1), (3, 3), (0, 0)]:
        neighbours = [
            v[r + dr, col + dc]
            for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))
            if 0 <= r + dr < 5 and 0 <= col + dc < 5
        ]
        expected = c[r, col] * (-1 + 0.99 * max(neighbours)) + (1 - c[r, col]) * -1
        assert v[r, col] == pytest.approx(expected)
    # The leak: the centre, 4 moves from either goal, believes it is worth far more than the
    # time-limited optimum (staying put, 0) and goes for a goal it cannot reach in 3 steps.
    assert v[2, 2] > 10 and exact.backward_induction(TWO_GOAL, 3, 0.99)[3, 12].max() == 0.0


def test_perceived_continuation_matches_simulation():
    behaviour = exact.uniform_policy(TWO_GOAL)
    c = exact.perceived_continuation(TWO_GOAL, behaviour, 3)
    env = gym.make("tl/TwoGoalGridworld-v0")
    visits = np.zeros(25)
    last = np.zeros(25)
    rng = np.random.default_rng(1)
    for episode in range(20_000):
        state, _ = env.reset(seed=episode)
        for t in range(3):
            visits[state] += 1
            last[state] += t == 2
            state, _, terminated, _, _ = env.step(rng.integers(5))
            if terminated:
                break
    seen = visits > 0
    assert np.allclose((1 - last / np.maximum(visits, 1))[seen], c[seen], atol=0.03)


def test_last_moment_time_unaware_optimum():
    # Section 2.1: jump with probability 0.5 at T=2 (value 0.25), never for T > 2.
    at_two = exact.last_moment_time_unaware_optimum(LAST_MOMENT, 2, 1.0)
    assert at_two.p_jump == pytest.approx(0.5, abs=1e-6)
    assert at_two.value == pytest.approx(0.25)
    for time_limit in (3, 4, 5, 8):
        optimum = exact.last_moment_time_unaware_optimum(LAST_MOMENT, time_limit, 1.0)
        assert optimum.p_jump == 0.0 and optimum.value == 0.0
    # With T=1 there is no trap left: jump.
    assert exact.last_moment_time_unaware_optimum(LAST_MOMENT, 1, 1.0).p_jump == 1.0


def test_the_time_unaware_return_at_three_steps_is_the_lessons_polynomial():
    # a jump at the first step (chance p) returns -1, at the second ((1 - p) p) 0, at the
    # last ((1 - p)^2 p) +1: J(p) = -p + (1 - p)^2 p = -2 p^2 + p^3
    p = np.linspace(0.0, 1.0, 11)
    returns = exact.last_moment_time_unaware_return(LAST_MOMENT, 3, 1.0, p)
    np.testing.assert_allclose(returns, -2 * p**2 + p**3, atol=1e-12)
    assert np.all(returns[1:] < 0)  # no way of randomising pays


def test_the_papers_two_thirds_recursion_approximates_the_fixed_point_and_heads_the_same_way():
    from tl_core.analysis.two_goal import cells_heading_for_the_far_goal

    behaviour = exact.uniform_policy(TWO_GOAL)
    exact_q = exact.time_unaware_fixed_point(TWO_GOAL, behaviour, 3, 0.99)
    papers = exact.time_unaware_fixed_point(TWO_GOAL, behaviour, 3, 0.99, continuation=2 / 3)
    v = papers.max(-1).reshape(5, 5)
    # v(s) = 2/3 (-1 + gamma max v(s')) + 1/3 (-1) away from the goals, 49 and 19 beside them
    assert v[0, 3] == pytest.approx(49.0) and v[3, 0] == pytest.approx(19.0)
    neighbours = max(v[1, 2], v[3, 2], v[2, 1], v[2, 3])
    assert v[2, 2] == pytest.approx(2 / 3 * (-1 + 0.99 * neighbours) + 1 / 3 * -1)
    assert v[2, 2] == pytest.approx(12.0, abs=0.05)  # the exact fixed point: 12.4
    assert exact_q.max(-1)[12] == pytest.approx(12.38, abs=0.01)
    far = cells_heading_for_the_far_goal(exact_q)
    assert len(far) == 4 and cells_heading_for_the_far_goal(papers) == far

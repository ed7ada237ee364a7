"""Exact returns of Queue of Cars policies (section 2.3, Fig. 2) against dynamic programming,
an independent recursion and Monte Carlo rollouts of the Gymnasium environment."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest

import tl_core.envs  # noqa: F401  (registers tl/QueueOfCars-v0)
from tl_core import exact
from tl_core.analysis import queue_of_cars
from tl_core.analysis.queue_of_cars import (
    best_time_unaware,
    expected_return,
    optimum_p_dangerous,
    optimum_return,
    seed_spread,
)
from tl_core.envs.queue_of_cars import DANGEROUS, N_SLOTS, SAFE, queue_of_cars_model
from tl_core.presets import get_preset

PRESET = get_preset("queue-of-cars-ppo").config
T, GAMMA = PRESET.time_limit, PRESET.gamma


def all_deterministic_time_unaware() -> list[np.ndarray]:
    return [np.array([(i >> slot) & 1 for slot in range(N_SLOTS)], float) for i in range(512)]


def recursive_return(p_dangerous: np.ndarray, time_limit: int, gamma: float) -> float:
    """V(slot, tau) written out from the transition table, one state at a time."""
    model = queue_of_cars_model()

    @functools.cache
    def value(state: int, tau: int) -> float:
        if tau == 0 or model.terminal[state]:
            return 0.0
        p = p_dangerous[tau - 1, state]
        total = 0.0
        for action, weight in ((DANGEROUS, p), (SAFE, 1.0 - p)):
            for successor in np.flatnonzero(model.transitions[state, action]):
                chance = model.transitions[state, action, successor]
                reward = model.rewards[state, action, successor]
                total += weight * chance * (reward + gamma * value(int(successor), tau - 1))
        return total

    return value(0, time_limit)


def monte_carlo_return(
    p_dangerous: np.ndarray, time_limit: int, gamma: float, episodes: int, seed: int
) -> tuple[float, float]:
    """(mean, standard error) of the discounted return over rollouts of the Gymnasium env."""
    env = gym.make("tl/QueueOfCars-v0", max_episode_steps=time_limit)
    rng = np.random.default_rng(seed)
    returns = np.zeros(episodes)
    for episode in range(episodes):
        slot, _ = env.reset(seed=seed + episode)
        for elapsed in range(time_limit + 1):
            tau = time_limit - elapsed
            action = DANGEROUS if rng.random() < p_dangerous[tau - 1, slot] else SAFE
            slot, reward, terminated, truncated, _ = env.step(action)
            returns[episode] += gamma**elapsed * reward
            if terminated or truncated:
                break
        else:
            raise AssertionError("the TimeLimit wrapper did not truncate at T")
    return float(returns.mean()), float(returns.std(ddof=1) / np.sqrt(episodes))


def test_the_preset_is_the_envs_default():
    assert (T, GAMMA) == (15, 0.99)


def test_the_optimums_return_is_backward_inductions_start_value():
    model = queue_of_cars_model()
    q = exact.backward_induction(model, T, GAMMA)
    start_value = float(exact.start_value(model, q[T].max(-1)))
    assert optimum_return(T, GAMMA) == pytest.approx(start_value, abs=1e-12)
    p_optimum, _ = optimum_p_dangerous(T, GAMMA)
    assert expected_return(p_optimum, T, GAMMA) == pytest.approx(start_value, abs=1e-12)


def test_expected_return_matches_a_recursion_over_the_transition_table():
    rng = np.random.default_rng(0)
    time_limit = 11
    p = rng.random((time_limit, N_SLOTS))
    assert expected_return(p, time_limit, 0.9) == pytest.approx(
        recursive_return(p, time_limit, 0.9), abs=1e-12
    )


def test_a_row_of_probabilities_is_the_time_unaware_policy_of_equal_rows():
    p = np.linspace(0.1, 0.9, N_SLOTS)
    assert expected_return(p, T, GAMMA) == expected_return(np.tile(p, (T, 1)), T, GAMMA)


def test_expected_return_matches_monte_carlo_of_the_gymnasium_env():
    deterministic = np.tile([0, 1, 1, 0, 1, 0, 0, 1, 1], (T, 1)).astype(float)
    # near the optimum, so that reading the wrong row (tau instead of tau - 1) costs 10 s.e.
    time_aware_stochastic = 0.1 + 0.8 * optimum_p_dangerous(T, GAMMA)[0]
    for seed, p in enumerate((deterministic, time_aware_stochastic)):
        mean, stderr = monte_carlo_return(p, T, GAMMA, episodes=3000, seed=1000 * seed)
        assert abs(mean - expected_return(p, T, GAMMA)) < 4 * stderr


def test_bad_policies_are_refused():
    with pytest.raises(ValueError, match="rows"):
        expected_return(np.zeros((T - 1, N_SLOTS)), T, GAMMA)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        expected_return(np.full(N_SLOTS, 1.5), T, GAMMA)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        expected_return(np.full(N_SLOTS, np.nan), T, GAMMA)


@pytest.fixture(scope="module")
def deterministic_returns() -> list[tuple[np.ndarray, float]]:
    """Each of the 512 deterministic time-unaware policies and its return, one by one."""
    return [(p, expected_return(p, T, GAMMA)) for p in all_deterministic_time_unaware()]


def test_the_best_deterministic_time_unaware_policy_beats_each_of_the_512(deterministic_returns):
    best = best_time_unaware(T, GAMMA)
    returns = [value for _, value in deterministic_returns]
    assert best.deterministic_return == pytest.approx(max(returns), abs=1e-12)
    assert expected_return(np.array(best.deterministic_p), T, GAMMA) == pytest.approx(
        best.deterministic_return, abs=1e-12
    )
    assert best.deterministic_ties == sum(r > max(returns) - 1e-9 for r in returns)


def test_without_the_time_only_how_many_slots_overtake_matters(deterministic_returns):
    by_count: dict[int, list[float]] = {}
    for p, value in deterministic_returns:
        by_count.setdefault(int(p.sum()), []).append(value)
    for returns in by_count.values():
        assert max(returns) - min(returns) < 1e-12
    overtaking = int(sum(best_time_unaware(T, GAMMA).deterministic_p))
    assert best_time_unaware(T, GAMMA).deterministic_ties == len(by_count[overtaking])


def test_no_time_unaware_policy_reaches_the_time_limited_optimum():
    best = best_time_unaware(T, GAMMA)
    optimum = optimum_return(T, GAMMA)
    assert best.deterministic_return <= best.stochastic_return < optimum - 0.1
    for p in np.random.default_rng(2).random((200, N_SLOTS)):
        assert expected_return(p, T, GAMMA) <= best.stochastic_return + 1e-12
    for time_limit, gamma in ((6, 1.0), (10, 0.9), (25, 0.99)):
        stochastic = best_time_unaware(time_limit, gamma).stochastic_p
        assert (
            expected_return(np.array(stochastic), time_limit, gamma)
            <= optimum_return(time_limit, gamma) + 1e-12
        )


def test_gradient_ascent_ends_where_no_small_feasible_change_gains():
    best = best_time_unaware(T, GAMMA)
    p = np.array(best.stochastic_p)
    assert np.all((p >= 0) & (p <= 1))
    assert expected_return(p, T, GAMMA) == pytest.approx(best.stochastic_return, abs=1e-12)
    assert best.stochastic_return > best.deterministic_return + 1e-3
    for slot in range(N_SLOTS):
        for change in (-1e-3, 1e-3):
            moved = p.copy()
            moved[slot] = np.clip(moved[slot] + change, 0, 1)
            assert expected_return(moved, T, GAMMA) <= best.stochastic_return + 1e-12


def test_the_gradient_is_that_of_the_exact_return():
    p = np.random.default_rng(3).random(N_SLOTS)
    gradient = queue_of_cars._return_gradient(p, T, GAMMA)
    h = 1e-4
    for slot in range(N_SLOTS):
        up, down = p.copy(), p.copy()
        up[slot] += h
        down[slot] -= h
        slope = (expected_return(up, T, GAMMA) - expected_return(down, T, GAMMA)) / (2 * h)
        assert gradient[slot] == pytest.approx(slope, abs=1e-7)


def test_seed_spread_is_zero_for_identical_policies_and_positive_for_differing_ones():
    p_optimum, _ = optimum_p_dangerous(T, GAMMA)
    same = seed_spread([p_optimum, p_optimum.copy(), p_optimum.copy()])
    assert same == {"seeds": 3, "mean_std_p_dangerous": 0.0, "distinct_greedy_patterns": 1}

    patterns = [np.tile(p, (T, 1)) for p in all_deterministic_time_unaware()[:4]]
    differing = seed_spread(patterns)
    assert differing["distinct_greedy_patterns"] == 4
    # slots 0 and 1 each split the four seeds 2:2 (std 0.5), the other seven never differ
    assert differing["mean_std_p_dangerous"] == pytest.approx(2 * 0.5 / N_SLOTS)

    nearly_the_same = seed_spread([np.full((T, N_SLOTS), 0.6), np.full((T, N_SLOTS), 0.7)])
    assert nearly_the_same["distinct_greedy_patterns"] == 1
    assert nearly_the_same["mean_std_p_dangerous"] == pytest.approx(0.05)
    with pytest.raises(ValueError, match="no seeds"):
        seed_spread([])

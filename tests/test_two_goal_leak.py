"""Fig. 1 (section 2.2): measures of value leakage that fail on tables without it."""

from __future__ import annotations

import numpy as np
import pytest

from tl_core.analysis.two_goal import (
    cell_name,
    cells_heading_for_the_far_goal,
    exact_q,
    greedy_walk,
    leaking_cells,
    most_time_left,
    step_distances,
)
from tl_core.envs.tabular import deterministic_grid_model
from tl_core.envs.two_goal_gridworld import two_goal_model
from tl_core.presets import get_preset, resolve
from tl_core.time_limits import PEB, STANDARD, TIME_AWARE
from tl_core.train_tabular import train_tabular_seeds

T, GAMMA = 3, 0.99
MODEL = two_goal_model()
HIGH_GOAL, LOW_GOAL = 4, 20  # (0, 4) and (4, 0)
DIAGONAL = [0, 6, 12, 18, 24]  # 4 steps from both goals: out of reach with 3 steps
NEARER_THE_LOW_GOAL = [5, 10, 11, 15, 16, 17, 21, 22, 23]  # below the diagonal


def manhattan(state: int, goal: int) -> int:
    (r, c), (gr, gc) = divmod(state, 5), divmod(goal, 5)
    return abs(r - gr) + abs(c - gc)


def time_aware_at_most_time_left(time_limit: int = T) -> np.ndarray:
    """The time-limited optimum as a time-unaware table: Q*(tau_max(s), s, a) in each cell."""
    steps_left = most_time_left(MODEL, time_limit)
    return exact_q(TIME_AWARE, time_limit, GAMMA)[steps_left, np.arange(MODEL.n_states)]


@pytest.fixture(scope="module")
def learned_standard_table() -> np.ndarray:
    config = resolve(get_preset("two-goal-gridworld"), [])[0]
    assert (config.time_limit, config.gamma) == (T, GAMMA)
    return train_tabular_seeds(STANDARD.apply(config), [0])[0]["q"]


def test_cells_are_named_row_then_column():
    assert [cell_name(s) for s in (0, 4, 12, 20, 23)] == [
        "(0, 0)",
        "(0, 4)",
        "(2, 2)",
        "(4, 0)",
        "(4, 3)",
    ]


def test_step_distances_are_grid_distances_and_stop_at_goals():
    distances = step_distances(MODEL)
    for s in np.flatnonzero(~MODEL.terminal):
        for goal in (HIGH_GOAL, LOW_GOAL):
            assert distances[s, goal] == manhattan(s, goal)
    assert np.isinf(distances[HIGH_GOAL, 3])  # an episode does not go on from a goal


def test_most_time_left_is_the_limit_minus_the_distance_from_the_start():
    # Every non-goal cell is a start cell of the Two-Goal Gridworld: T left everywhere.
    steps_left = most_time_left(MODEL, T)
    assert np.all(steps_left[~MODEL.terminal] == T) and np.all(steps_left[MODEL.terminal] == 0)
    corner_start = deterministic_grid_model(
        3, 3, goal_rewards={(2, 2): 1.0}, move_cost=-1.0, stay_cost=0.0, start_cells=[(0, 0)]
    )
    expected = [[5, 4, 3], [4, 3, 2], [3, 2, 0]]
    np.testing.assert_array_equal(most_time_left(corner_start, 5).reshape(3, 3), expected)


def test_the_standard_fixed_point_leaks_into_the_out_of_reach_diagonal():
    cells = leaking_cells(exact_q(STANDARD, T, GAMMA), T, GAMMA)
    assert [c.state for c in cells] == DIAGONAL
    assert [c.name for c in cells] == ["(0, 0)", "(1, 1)", "(2, 2)", "(3, 3)", "(4, 4)"]
    assert all(c.steps_left == T and c.optimum == 0.0 for c in cells)
    assert [round(c.excess, 2) for c in cells] == [12.18, 12.38, 12.38, 12.38, 12.18]


def test_the_time_aware_optimum_does_not_leak_so_the_measure_can_fail():
    assert leaking_cells(time_aware_at_most_time_left(), T, GAMMA) == []
    assert leaking_cells(time_aware_at_most_time_left(), T, GAMMA, margin=1e-9) == []


def test_leaking_cells_have_no_goal_within_reach():
    optimum = exact_q(TIME_AWARE, T, GAMMA)
    for table in (exact_q(STANDARD, T, GAMMA), exact_q(PEB, T, GAMMA)):
        for cell in leaking_cells(table, T, GAMMA):
            assert min(manhattan(cell.state, g) for g in (HIGH_GOAL, LOW_GOAL)) > cell.steps_left
            assert optimum[cell.steps_left, cell.state].max() == pytest.approx(0.0)  # stay
            assert cell.value == pytest.approx(table[cell.state].max())


def test_a_q_learned_standard_table_leaks_into_the_same_cells(learned_standard_table):
    cells = leaking_cells(learned_standard_table, T, GAMMA)
    assert [c.state for c in cells] == DIAGONAL
    exact = {c.state: c.excess for c in leaking_cells(exact_q(STANDARD, T, GAMMA), T, GAMMA)}
    for cell in cells:
        assert cell.excess == pytest.approx(exact[cell.state], abs=1.5)


def test_the_standard_fixed_point_heads_for_the_far_goal_from_cells_nearer_the_near_one():
    far = cells_heading_for_the_far_goal(exact_q(STANDARD, T, GAMMA))
    assert [cell_name(s) for s in far] == ["(1, 0)", "(2, 1)", "(3, 2)", "(4, 3)"]
    for s in far:
        assert manhattan(s, LOW_GOAL) == T < manhattan(s, HIGH_GOAL)  # +20 in reach, +50 not


def test_peb_heads_for_the_far_goal_from_everywhere_and_the_time_aware_optimum_never():
    assert cells_heading_for_the_far_goal(exact_q(PEB, T, GAMMA)) == NEARER_THE_LOW_GOAL
    time_aware = exact_q(TIME_AWARE, T, GAMMA)
    assert cells_heading_for_the_far_goal(time_aware) == []
    assert cells_heading_for_the_far_goal(time_aware[T]) == []
    assert greedy_walk(time_aware, 11) == LOW_GOAL  # (2, 1): +20 is 3 steps away
    assert greedy_walk(time_aware, 12) == 12  # (2, 2): no goal in reach, it stays


def test_a_q_learned_standard_table_heads_for_the_far_goal_too(learned_standard_table):
    assert cells_heading_for_the_far_goal(learned_standard_table) == cells_heading_for_the_far_goal(
        exact_q(STANDARD, T, GAMMA)
    )

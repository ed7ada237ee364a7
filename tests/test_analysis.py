"""The paper's measures, computed once in `tl_core.analysis`, against exact solutions."""

from __future__ import annotations

import numpy as np
import pytest

from tl_core.analysis import queue_of_cars
from tl_core.analysis.last_moment import exact_p_jump
from tl_core.analysis.seeds import aggregate_curves, mean_and_stderr
from tl_core.analysis.two_goal import exact_q
from tl_core.envs.queue_of_cars import N_SLOTS
from tl_core.time_limits import PEB, STANDARD, TIME_AWARE, TIME_AWARE_PEB


def test_mean_and_stderr_is_the_sample_deviation_over_root_n():
    mean, stderr = mean_and_stderr([1.0, 2.0, 6.0])
    assert mean == pytest.approx(3.0)
    assert stderr == pytest.approx(np.sqrt(7.0) / np.sqrt(3.0))  # s^2 = (4 + 1 + 9) / 2
    assert mean_and_stderr([5.0]) == (5.0, 0.0)
    with pytest.raises(ValueError, match="no seeds"):
        mean_and_stderr([])


def test_curves_of_finished_seeds_give_the_scalar_rule_at_every_step():
    curves = [[{"step": s, "return": float(s * k)} for s in (10, 20, 30)] for k in (1, 2, 4)]
    aggregate = aggregate_curves(curves, "return")
    np.testing.assert_array_equal(aggregate.steps, [10, 20, 30])
    for i, step in enumerate((10, 20, 30)):
        mean, stderr = mean_and_stderr([step * k for k in (1, 2, 4)])
        assert aggregate.mean[i] == pytest.approx(mean)
        assert aggregate.stderr[i] == pytest.approx(stderr)
    assert list(aggregate.count) == [3, 3, 3]


def test_the_optimum_agrees_with_itself_and_not_with_its_opposite():
    p, _ = queue_of_cars.optimum_p_dangerous(15, 0.99)
    assert queue_of_cars.agreement(p, 15, 0.99) == 1.0
    assert queue_of_cars.agreement(1.0 - p, 15, 0.99) == 0.0
    assert queue_of_cars.judged_cells(15, 0.99) > 40


def test_no_time_unaware_choice_per_slot_reaches_the_papers_agreement():
    """Section 2.3: without the time an agent can only pick one action per slot; the best such
    choice, slot by slot, still disagrees with the optimum on many judged cells."""
    limit, gamma = 15, 0.99
    best = np.zeros((limit, N_SLOTS))
    for slot in range(N_SLOTS):
        scores = []
        for overtake in (0.0, 1.0):
            trial = best.copy()
            trial[:, slot] = overtake
            scores.append(queue_of_cars.agreement(trial, limit, gamma))
        best[:, slot] = float(np.argmax(scores))
    assert queue_of_cars.agreement(best, limit, gamma) < 0.9


def test_a_time_aware_agent_with_peb_has_the_time_aware_answers():
    np.testing.assert_array_equal(
        exact_p_jump(TIME_AWARE_PEB, 4, 1.0), exact_p_jump(TIME_AWARE, 4, 1.0)
    )
    np.testing.assert_array_equal(exact_q(TIME_AWARE_PEB, 3, 0.99), exact_q(TIME_AWARE, 3, 0.99))


def test_two_goal_exact_tables_are_the_papers_values():
    """Section 2.2: the standard agent's values beside the goals leak to 49 and 19, its
    centre cell to 12.4; with 3 steps left the centre's time-limited value is 0; PEB's target
    is the time-unlimited optimum."""
    standard = exact_q(STANDARD, 3, 0.99).max(-1)
    assert standard[3] == pytest.approx(49, abs=0.5) and standard[15] == pytest.approx(19, abs=0.5)
    assert standard[12] == pytest.approx(12.4, abs=0.05)
    assert exact_q(TIME_AWARE, 3, 0.99)[3, 12].max() == pytest.approx(0.0)
    assert exact_q(PEB, 3, 0.99).max(-1)[12] > 40

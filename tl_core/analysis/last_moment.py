"""The Last Moment problem (section 2.1): P(jump in A) by remaining time, learned and exact."""

from __future__ import annotations

import functools

import numpy as np

from tl_core import exact
from tl_core.envs.last_moment import JUMP, STATE_A, last_moment_model
from tl_core.time_limits import Switches


def greedy_p_jump(q: np.ndarray, time_aware: bool) -> np.ndarray:
    """The greedy P(jump in A) of a table: per remaining time 1..T (time-aware), or a
    scalar."""
    if time_aware:
        return (q[1:, STATE_A].argmax(-1) == JUMP).astype(float)
    return np.asarray(float(q[STATE_A].argmax() == JUMP))


def learned_p_jump(tables: list[np.ndarray], time_aware: bool, time_limit: int) -> np.ndarray:
    """P(jump in A) per remaining time 1..T: each seed's greedy choice, averaged over seeds."""
    per_seed = [
        np.broadcast_to(greedy_p_jump(np.asarray(table), time_aware), (time_limit,))
        for table in tables
    ]
    return np.mean(per_seed, axis=0)


@functools.lru_cache(maxsize=64)
def exact_p_jump(switches: Switches, time_limit: int, gamma: float) -> np.ndarray:
    """The right answer per remaining time 1..T for an agent with these switches.

    Time-aware: the time-limited optimum (backward induction). PEB: the time-unlimited optimum
    (value iteration), never to jump for gamma > 1/2. Standard: the best stochastic policy
    without the time.
    """
    model = last_moment_model()
    if switches.time_aware:
        answer = greedy_p_jump(exact.backward_induction(model, time_limit, gamma), True)
    elif switches.peb:
        q = exact.value_iteration(model, min(gamma, 0.999))
        answer = np.full(time_limit, float(greedy_p_jump(q, False)))
    else:
        optimum = exact.last_moment_time_unaware_optimum(model, time_limit, gamma)
        answer = np.full(time_limit, optimum.p_jump)
    answer.setflags(write=False)
    return answer


def p_jump_by_remaining(time_limit: int, p_jump) -> dict[str, float]:
    """P(jump in A) keyed by remaining time "1".."T"; a scalar is the same under every key."""
    p = np.broadcast_to(np.asarray(p_jump, dtype=float), (time_limit,))
    return {str(tau): round(float(p[tau - 1]), 6) for tau in range(1, time_limit + 1)}

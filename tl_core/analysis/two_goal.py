"""The Two-Goal Gridworld (section 2.2, Fig. 1): the table each agent converges to."""

from __future__ import annotations

import functools

import numpy as np

from tl_core import exact
from tl_core.envs.two_goal_gridworld import two_goal_model
from tl_core.time_limits import Switches


@functools.lru_cache(maxsize=32)
def exact_q(switches: Switches, time_limit: int, gamma: float) -> np.ndarray:
    """Q[tau, s, a] (time-aware) or Q[s, a]: what Q-learning with random actions converges to.

    Time-aware: the time-limited optimum (backward induction). PEB: the time-unlimited optimum
    (value iteration). Standard: the aliased fixed point of a learner that does not see the
    time and treats timeouts as terminations (the "value leakage" of section 2.2).
    """
    model = two_goal_model()
    if switches.time_aware:
        q = exact.backward_induction(model, time_limit, gamma)
    elif switches.peb:
        q = exact.value_iteration(model, min(gamma, 0.999))
    else:
        policy = exact.uniform_policy(model)
        q = exact.time_unaware_fixed_point(model, policy, time_limit, gamma)
    q.setflags(write=False)
    return q

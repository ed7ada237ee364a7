"""Exact answers: what each objective is worth, and what each agent converges to.

Every function takes an environment id (`TWO_GOAL`, `LAST_MOMENT`, ...) and returns numpy
arrays or numbers computed by dynamic programming (`tl_core.exact`). Tables indexed by the
remaining time use tau = T - t directly: row 0 is "no time left", rows 1..T the stack of
MDPs of section 2.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from tl_core import exact
from tl_core.analysis import last_moment, queue_of_cars, two_goal
from tl_core.envs.factory import tabular_model
from tl_core.envs.tabular import TabularModel
from tl_core.exact import StochasticOptimum
from tl_core.solve import env_defaults
from tl_core.solve import solve as solve_result
from tl_core.time_limits import Switches

LAST_MOMENT = "tl/LastMoment-v0"
TWO_GOAL = "tl/TwoGoalGridworld-v0"
QUEUE_OF_CARS = "tl/QueueOfCars-v0"
DIFFICULT_GRIDWORLD = "tl/DifficultGridworld-v0"
CONSTANT_PROBE = "tl/ProbeConstant-v0"
LAST_STATE_PROBE = "tl/ProbeLastState-v0"


def model(env_id: str, **options: Any) -> TabularModel:
    """The exact model of a tabular environment: transitions, rewards, terminal states,
    start distribution, state and action names."""
    return tabular_model(env_id, options)


def default_settings(env_id: str) -> tuple[int, float]:
    """The environment's default time limit T and discount gamma."""
    return env_defaults(env_id)


def solve(
    env_id: str,
    time_limit: int | None = None,
    gamma: float | None = None,
    objective: str = "time-limited",
) -> dict[str, Any]:
    """What `tl solve` prints: the exact answer for "time-limited" (equation 2),
    "time-unlimited" (equation 1) or "time-unaware" (the best a learner without the time
    gets), with its return under `["metrics"]["return"]` and the tables described."""
    return solve_result(env_id, time_limit, gamma, objective)


def time_limited_q(
    env_id: str, time_limit: int, gamma: float, options: Mapping[str, Any] | None = None
) -> np.ndarray:
    """Q*[tau, s, a] of the time-limited objective (equation 2) by backward induction: what a
    time-aware agent learns. `options` go to the environment (`{"reward": 1.0}`)."""
    return exact.backward_induction(model(env_id, **(options or {})), time_limit, gamma)


def time_unlimited_q(
    env_id: str, gamma: float, options: Mapping[str, Any] | None = None
) -> np.ndarray:
    """Q*[s, a] of the time-unlimited objective (equation 1) by value iteration: what a PEB
    agent learns. Needs gamma < 1 where returns would be unbounded."""
    return exact.value_iteration(model(env_id, **(options or {})), gamma)


def time_unaware_q(
    env_id: str,
    time_limit: int,
    gamma: float,
    continuation: float | None = None,
    options: Mapping[str, Any] | None = None,
) -> np.ndarray:
    """Q[s, a] that Q-learning with random actions converges to when it neither sees the time
    nor bootstraps at timeouts (the standard agent, section 2.2). `continuation` replaces the
    perceived chance that a step is not the last by one number (the paper's 2/3)."""
    env = model(env_id, **(options or {}))
    return exact.time_unaware_fixed_point(
        env, exact.uniform_policy(env), time_limit, gamma, continuation=continuation
    )


def exact_q(agent: str | Switches, env_id: str, time_limit: int, gamma: float) -> np.ndarray:
    """The table an agent ("standard", "ta", "peb", "ta+peb") converges to under random
    actions: time-limited for TA (a tabular TA+PEB agent learns the same, equation 3),
    time-unlimited for PEB, the aliased fixed point for the standard agent."""
    switches = agent if isinstance(agent, Switches) else Switches.parse(agent)
    if switches.time_aware:
        return time_limited_q(env_id, time_limit, gamma)
    if switches.peb:
        return time_unlimited_q(env_id, gamma)
    return time_unaware_q(env_id, time_limit, gamma)


def perceived_continuation(
    env_id: str, time_limit: int, options: Mapping[str, Any] | None = None
) -> np.ndarray:
    """P(not the last step | s) per state, as a learner that cannot see the time perceives
    it under random actions (section 2)."""
    env = model(env_id, **(options or {}))
    return exact.perceived_continuation(env, exact.uniform_policy(env), time_limit)


def start_return(env_id: str, values_at_start: np.ndarray) -> float:
    """The expected return from the reset distribution, given V[s] at the first step."""
    return float(exact.start_value(model(env_id), values_at_start))


def greedy_return(
    env_id: str, q: np.ndarray, time_limit: int, gamma: float, time_aware: bool
) -> float:
    """The exact time-limited return (equation 2) of the greedy policy of a table: Q[tau, s, a]
    when `time_aware`, Q[s, a] otherwise."""
    env = model(env_id)
    values = exact.evaluate_policy(
        env, exact.greedy(np.asarray(q)), time_limit, gamma, time_aware=time_aware
    )
    return float(exact.start_value(env, values[time_limit]))


def time_unaware_values(
    env_id: str,
    time_limit: int,
    gamma: float,
    lam: float,
    at_truncation: str,
    options: Mapping[str, Any] | None = None,
) -> np.ndarray:
    """V[s] that a time-unaware learner of lambda-returns converges to under random actions,
    with "stop" (equation 4), "bootstrap" (equation 6) or "reset" (bootstrapping from the next
    episode's first state) at each truncation."""
    env = model(env_id, **(options or {}))
    return exact.time_unaware_lambda_values(
        env, exact.uniform_policy(env), time_limit, gamma, lam, at_truncation
    )


def time_limited_values(
    env_id: str, time_limit: int, gamma: float, options: Mapping[str, Any] | None = None
) -> np.ndarray:
    """V[tau, s] of random actions under the time limit (equation 3): what a time-aware
    learner of their values converges to."""
    env = model(env_id, **(options or {}))
    return exact.evaluate_policy(
        env, exact.uniform_policy(env), time_limit, gamma, time_aware=False
    )


# -- the Last Moment problem (section 2.1) ---------------------------------------------------


def last_moment_return(time_limit: int, p_jump: float | np.ndarray, gamma: float = 1.0):
    """J(p): the expected return of jumping from A with probability p at every step, the only
    policies an agent that cannot see the time has."""
    return exact.last_moment_time_unaware_return(model(LAST_MOMENT), time_limit, gamma, p_jump)


def last_moment_best_time_unaware(time_limit: int, gamma: float = 1.0) -> StochasticOptimum:
    """The best P(jump) without the time (`.p_jump`) and its return (`.value`)."""
    return exact.last_moment_time_unaware_optimum(model(LAST_MOMENT), time_limit, gamma)


def p_jump(tables: np.ndarray, time_aware: bool, time_limit: int) -> np.ndarray:
    """Greedy P(jump in A) per remaining time 1..T of one Q table, or the mean over a stack
    of tables (one per seed)."""
    tables = np.asarray(tables)
    one_table = tables.ndim == (3 if time_aware else 2)
    stack = [tables] if one_table else list(tables)
    return last_moment.learned_p_jump(stack, time_aware, time_limit)


def exact_p_jump(agent: str | Switches, time_limit: int, gamma: float = 1.0) -> np.ndarray:
    """The right P(jump) per remaining time 1..T for an agent with these switches."""
    switches = agent if isinstance(agent, Switches) else Switches.parse(agent)
    return last_moment.exact_p_jump(switches, time_limit, gamma)


# -- the Two-Goal Gridworld (section 2.2) ----------------------------------------------------


def cells_heading_for_the_far_goal(q: np.ndarray) -> list[int]:
    """Cells of a Two-Goal table Q[s, a] whose greedy walk goes to +50 though +20 is nearer."""
    return two_goal.cells_heading_for_the_far_goal(np.asarray(q))


def cell_name(state: int) -> str:
    """ "(row, column)" of a Two-Goal Gridworld state, row 0 at the top."""
    return two_goal.cell_name(state)


def moves_between(env_id: str, start: int, end: int) -> float:
    """The fewest moves from state `start` to state `end` (inf if never)."""
    return float(two_goal.step_distances(model(env_id))[start, end])


def goals(env_id: str = TWO_GOAL) -> tuple[int, int]:
    """The states of the larger and of the smaller goal."""
    return two_goal.goals_by_reward(model(env_id))


# -- the Queue of Cars (section 2.3); arrays [tau - 1, slot] ---------------------------------


def queue_optimum_p_dangerous(time_limit: int, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """The time-limited optimum's P(dangerous) per remaining time and slot, and where it has no
    preference (the exit is out of reach)."""
    return queue_of_cars.optimum_p_dangerous(time_limit, gamma)


def queue_p_dangerous(agent: Any, time_aware: bool, time_limit: int) -> np.ndarray:
    """P(dangerous) per remaining time and slot of a Q table (greedy: 0 or 1) or of a PPO
    policy (anything with `probabilities_of`)."""
    if isinstance(agent, np.ndarray):
        return queue_of_cars.table_p_dangerous(agent, time_aware, time_limit)
    return queue_of_cars.policy_p_dangerous(agent, time_limit, time_aware)


def queue_agreement(p_dangerous: np.ndarray, time_limit: int, gamma: float) -> float:
    """Share of the cells where the optimum clearly prefers one action in which the agent
    overtakes exactly when the optimum does."""
    return queue_of_cars.agreement(p_dangerous, time_limit, gamma)


def queue_return(p_dangerous: np.ndarray, time_limit: int, gamma: float) -> float:
    """The exact expected return from the start of a policy that overtakes with probability
    `p_dangerous[tau - 1, slot]` (one row of 9: a time-unaware policy)."""
    return queue_of_cars.expected_return(p_dangerous, time_limit, gamma)


def queue_optimum_return(time_limit: int, gamma: float) -> float:
    """The return of the time-limited optimum."""
    return queue_of_cars.optimum_return(time_limit, gamma)


def queue_best_time_unaware(time_limit: int, gamma: float) -> queue_of_cars.TimeUnawareBest:
    """The best policies that cannot see the time: one action per slot
    (`.deterministic_p`, `.deterministic_return`) and randomised (`.stochastic_p`,
    `.stochastic_return`)."""
    return queue_of_cars.best_time_unaware(time_limit, gamma)

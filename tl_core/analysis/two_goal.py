"""The Two-Goal Gridworld (section 2.2, Fig. 1): the table each agent converges to, and
measures of the value leakage of section 2.2 that a table without it fails.

- `exact_q`: the exact table of each agent.
- `leaking_cells`: cells out of reach of both goals whose time-unaware value exceeds the
  time-limited optimum there.
- `cells_heading_for_the_far_goal`: cells whose greedy walk goes to +50 though +20 is nearer.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from tl_core import exact
from tl_core.envs.tabular import TabularModel
from tl_core.envs.two_goal_gridworld import two_goal_model
from tl_core.time_limits import TIME_AWARE, Switches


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


def cell_name(state: int) -> str:
    """ "(row, column)" of a Two-Goal Gridworld state, row 0 at the top."""
    _, cols = two_goal_model().grid_shape  # type: ignore[misc]
    row, column = divmod(int(state), cols)
    return f"({row}, {column})"


def step_distances(model: TabularModel) -> np.ndarray:
    """D[s, s2]: the fewest steps from s to s2 (np.inf if never), by breadth-first search.

    An episode ends on entering a terminal state, so no path goes on from one.
    """
    one_step = (model.transitions.sum(1) > 0) & ~model.terminal[:, None]
    distances = np.full((model.n_states, model.n_states), np.inf)
    np.fill_diagonal(distances, 0.0)
    reached = np.eye(model.n_states, dtype=bool)
    for steps in range(1, model.n_states):
        reached_now = reached | (reached.astype(int) @ one_step.astype(int) > 0)
        distances[reached_now & ~reached] = steps
        if np.array_equal(reached_now, reached):
            break
        reached = reached_now
    return distances


def most_time_left(model: TabularModel, time_limit: int) -> np.ndarray:
    """tau_max[s] = T - min over start cells s0 of D[s0, s]: the most steps an agent can have
    left when it is in s; below 1 where it never acts in s (goals, cells out of reach).

    An episode starts in a cell of the start distribution with T steps left, and the earliest
    it can be in s is its distance from there. In the Two-Goal Gridworld every non-goal cell
    is a start cell, so this is T everywhere: "from each remaining cell, the agent has between
    1 and 3 steps" (section 2.2, T=3).
    """
    from_start = step_distances(model)[model.start > 0].min(0)
    acting = np.isfinite(from_start) & ~model.terminal
    return np.where(acting, time_limit - from_start, 0).astype(int)


@dataclass(frozen=True)
class LeakingCell:
    """A cell whose time-unaware greedy value exceeds what any time-limited agent can get."""

    state: int
    steps_left: int  # the most time an agent can have left there (`most_time_left`)
    value: float  # max_a Q(s, a) of the time-unaware table
    optimum: float  # max_a Q*(steps_left, s, a), the time-limited optimum (equation 2)

    @property
    def excess(self) -> float:
        return self.value - self.optimum

    @property
    def name(self) -> str:
        return cell_name(self.state)


def leaking_cells(
    q: np.ndarray, time_limit: int, gamma: float, margin: float = 1.0
) -> list[LeakingCell]:
    """Cells "out of reach" into which values leak (section 2.2): those from which no goal can
    be reached in the most time an agent can have left there, and where the greedy value of
    the time-unaware table `q[s, a]` exceeds the time-limited optimum there by over `margin`.

    From such a cell the best any agent can do is step costs (here: stay, 0), so a larger
    value can only come from bootstrapping on states the episode never reaches in time: "the
    confusion during training due to state aliasing can create a leakage of the values to
    states that are out of reach". The time-limited optimum is compared at the most time left
    (`most_time_left`), the most generous time an agent can have there. The standard agent's
    fixed point has such cells; the time-aware optimum, read at each cell's most time left,
    has none, nor has any table that learned the time-limited values. A time-unlimited table
    (PEB, section 3.1) has them too, by design: its values are those without a time limit.
    The default `margin` is one movement's cost: above Q-learning's noise, far below the ~12
    that leaks into the out-of-reach cells at T=3.
    """
    model = two_goal_model()
    optimum = exact_q(TIME_AWARE, time_limit, gamma).max(-1)
    steps_left = most_time_left(model, time_limit)
    to_a_goal = step_distances(model)[:, model.terminal].min(1)
    values = np.asarray(q).max(-1)
    cells = []
    for s in np.flatnonzero(~model.terminal & (steps_left >= 1)):
        tau = int(steps_left[s])
        if to_a_goal[s] <= tau:
            continue
        if values[s] > optimum[tau, s] + margin:
            cells.append(LeakingCell(int(s), tau, float(values[s]), float(optimum[tau, s])))
    return cells


def greedy_walk(q: np.ndarray, state: int, max_steps: int = 20) -> int:
    """Where the greedy policy of `q` leads from `state`: the goal it enters, or where it is
    after `max_steps` steps. A time-unaware `q[s, a]` acts the same at every step; a
    time-aware `q[tau, s, a]` starts with T = len(q) - 1 steps left and stops when none are."""
    model = two_goal_model()
    time_aware = np.ndim(q) == 3
    steps = min(max_steps, len(q) - 1) if time_aware else max_steps
    for step in range(steps):
        if model.terminal[state]:
            break
        values = q[len(q) - 1 - step, state] if time_aware else q[state]
        state = int(model.transitions[state, int(np.argmax(values))].argmax())
    return state


def cells_heading_for_the_far_goal(q: np.ndarray, max_steps: int = 20) -> list[int]:
    """Non-goal cells from which the greedy walk (`greedy_walk`) of `q` enters the +50 goal
    although the +20 goal is nearer (fewer steps).

    How to read the count: the time-unlimited optimum (PEB, section 3.1) heads for +50 from
    every such cell on purpose, as without a time limit the detour pays (all 9 at 5x5). The
    time-aware greedy walk from T=3 steps left heads for it from none, as +50 is out of reach
    from all of them. A time-unaware table that heads for +50 from some of them is steered by
    the values that leaked from +50 into cells out of its reach: the standard agent's fixed
    point at T=3 does so from the 4 cells 3 steps from +20 (within reach) and 5 from +50
    (out of reach), where the paper's words are that it "always tries to go for the closest
    goal even if the remaining time is not sufficient" (Fig. 1b).
    """
    model = two_goal_model()
    high_goal, low_goal = goals_by_reward(model)
    distances = step_distances(model)
    return [
        int(s)
        for s in np.flatnonzero(~model.terminal)
        if distances[s, low_goal] < distances[s, high_goal]
        and greedy_walk(q, int(s), max_steps) == high_goal
    ]


def goals_by_reward(model: TabularModel) -> tuple[int, int]:
    """The two goal states, the one entered with the larger reward first."""
    entering = np.where(model.transitions > 0, model.rewards, -np.inf).max((0, 1))
    goals = np.flatnonzero(model.terminal)
    high, low = goals[np.argsort(-entering[goals])]
    return int(high), int(low)

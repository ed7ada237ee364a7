"""Exact dynamic-programming answers, the ground truth every tabular result is checked against.

Arrays indexed by remaining time use the index tau = T - t directly: row 0 is "no time
left" (all zeros), rows 1..T are the stack of MDPs of section 2.

- `backward_induction`: the time-limited optimum Q*[tau, s, a] (what a TA agent learns).
- `value_iteration`: the time-unlimited optimum Q*[s, a] (what a PEB agent learns).
- `time_unaware_fixed_point`: what a time-unaware learner converges to when it treats
  timeouts as terminal, under a given behaviour policy: the value leakage of section 2.2.
- `time_unaware_lambda_values`: the same for a learner of lambda-returns (TD(0) to Monte
  Carlo, GAE's value targets), with each treatment of a truncation.
- `last_moment_time_unaware_optimum`: the best stochastic policy without the time (2.1).
- `best_stationary_policy`: the same for any tabular model, by exact natural policy
  gradient (a local optimum): what a time-unaware policy-gradient learner aims at.
- `epsilon_greedy_fixed_point`: the time-unaware fixed point under an epsilon-greedy
  behaviour around a given greedy policy.
"""

from __future__ import annotations

import contextlib
import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np

from tl_core.envs.tabular import TabularModel


class NotConverged(RuntimeError):
    """Value iteration did not converge (an undiscounted objective with unbounded returns)."""


def _continuation(model: TabularModel) -> np.ndarray:
    """P(s2 | s, a) restricted to non-terminal successors: the part that bootstraps."""
    return model.transitions * ~model.terminal[None, None, :]


def backward_induction(model: TabularModel, time_limit: int, gamma: float) -> np.ndarray:
    """Q[tau, s, a] = R[s, a] + gamma * sum_s2 P(s2 | s, a) max_a2 Q[tau - 1, s2, a2].

    The time-limited objective of equation 2: the return stops at the limit.
    """
    reward = model.expected_rewards
    going_on = _continuation(model)
    q = np.zeros((time_limit + 1, model.n_states, model.n_actions))
    for tau in range(1, time_limit + 1):
        q[tau] = reward + gamma * going_on @ q[tau - 1].max(-1)
    return q


def value_iteration(
    model: TabularModel, gamma: float, tol: float = 1e-10, max_iterations: int = 100_000
) -> np.ndarray:
    """Q[s, a] of the time-unlimited objective of equation 1, by value iteration."""
    reward = model.expected_rewards
    going_on = _continuation(model)
    q = np.zeros((model.n_states, model.n_actions))
    for _ in range(max_iterations):
        updated = reward + gamma * going_on @ q.max(-1)
        if not np.all(np.isfinite(updated)) or np.abs(updated).max() > 1e12:
            break
        if np.abs(updated - q).max() < tol:
            return updated
        q = updated
    raise NotConverged(
        f"value iteration did not converge with gamma={gamma}: "
        "the time-unlimited return is unbounded; use gamma < 1"
    )


def greedy(q: np.ndarray) -> np.ndarray:
    """A deterministic greedy policy as one-hot probabilities over the last axis."""
    return np.eye(q.shape[-1])[q.argmax(-1)]


def evaluate_policy(
    model: TabularModel, policy: np.ndarray, time_limit: int, gamma: float, *, time_aware: bool
) -> np.ndarray:
    """V[..., tau, s] of a policy under the time limit (equation 2).

    A time-aware `policy[..., tau, s, a]` gives action probabilities at remaining time tau
    (row 0 unused); a time-unaware one, `policy[..., s, a]`, is the same at every tau. Leading
    axes are batch (seeds, candidate policies): that is why the caller says which it is.
    """
    if not time_aware:
        policy = np.repeat(policy[..., None, :, :], time_limit + 1, axis=-3)
    elif policy.shape[-3] != time_limit + 1:
        raise ValueError(f"a time-aware policy for T={time_limit} has {time_limit + 1} rows")
    reward = model.expected_rewards
    going_on = _continuation(model)
    v = np.zeros(policy.shape[:-1])
    for tau in range(1, time_limit + 1):
        q = reward + gamma * np.einsum("sat,...t->...sa", going_on, v[..., tau - 1, :])
        v[..., tau, :] = (policy[..., tau, :, :] * q).sum(-1)
    return v


def start_value(model: TabularModel, values_at_start) -> np.ndarray:
    """The expected return from the reset distribution, given V[..., s] at the first step."""
    return np.asarray(values_at_start) @ model.start


def visit_distribution(model: TabularModel, behaviour: np.ndarray, time_limit: int) -> np.ndarray:
    """d[tau, s]: probability that an episode is in s with tau steps left, under `behaviour`.

    `behaviour[s, a]` is time-unaware, like the learner whose view it describes.
    """
    step = np.einsum("sa,sat->st", behaviour, _continuation(model))
    d = np.zeros((time_limit + 1, model.n_states))
    d[time_limit] = model.start
    for tau in range(time_limit, 1, -1):
        d[tau - 1] = d[tau] @ step
    return d


def perceived_continuation(model: TabularModel, behaviour: np.ndarray, time_limit: int):
    """P(not the last step | s) as a time-unaware learner perceives it (section 2).

    States never visited get 1: nothing about them is learned anyway.
    """
    d = visit_distribution(model, behaviour, time_limit)
    visits = d[1:].sum(0)
    last = d[1]
    return np.where(visits > 0, 1.0 - last / np.where(visits > 0, visits, 1.0), 1.0)


def time_unaware_fixed_point(
    model: TabularModel,
    behaviour: np.ndarray,
    time_limit: int,
    gamma: float,
    tol: float = 1e-12,
    max_iterations: int = 1_000_000,
    continuation: float | np.ndarray | None = None,
) -> np.ndarray:
    """Q(s, a) = r + gamma * P(not the last step | s) * E[max_a2 Q(s2, a2)] (section 2.2).

    The fixed point of Q-learning without the remaining time that does not bootstrap at
    timeouts: its targets mix "bootstrap" (the episode goes on) and "stop" (timeout) in the
    proportions the behaviour policy visits each state at each remaining time
    (`perceived_continuation`). `continuation` replaces those chances by given ones: the
    paper's v(s) = 2/3 (-1 + gamma max v(s')) + 1/3 (-1) for the Two-Goal Gridworld is this
    equation with 2/3 in every cell, an approximation, as the chance varies from cell to cell
    (the centre is worth 12.0 by it and 12.4 at the exact fixed point).
    """
    chance = (
        perceived_continuation(model, behaviour, time_limit)
        if continuation is None
        else np.broadcast_to(np.asarray(continuation, dtype=float), (model.n_states,))
    )
    going_on = _continuation(model) * chance[:, None, None]
    reward = model.expected_rewards
    q = np.zeros((model.n_states, model.n_actions))
    for _ in range(max_iterations):
        updated = reward + gamma * going_on @ q.max(-1)
        if np.abs(updated - q).max() < tol:
            return updated
        q = updated
    raise NotConverged("the time-unaware fixed point did not converge")


def epsilon_greedy(q: np.ndarray, epsilon: float) -> np.ndarray:
    """The behaviour policy[s, a]: a uniformly random action with probability epsilon, else
    the greedy one of q (the first of equal values)."""
    uniform = np.full(q.shape, 1.0 / q.shape[-1])
    return epsilon * uniform + (1.0 - epsilon) * greedy(q)


@dataclass(frozen=True)
class BehaviourFixedPoint:
    q: np.ndarray  # Q[s, a], the time-unaware fixed point under `behaviour`
    behaviour: np.ndarray  # policy[s, a], epsilon-greedy around a fixed greedy policy


def epsilon_greedy_fixed_point(
    model: TabularModel,
    time_limit: int,
    gamma: float,
    epsilon: float,
    around: np.ndarray | None = None,
) -> BehaviourFixedPoint:
    """The time-unaware fixed point (`time_unaware_fixed_point`, section 2.2) under a behaviour
    that is epsilon-greedy around the greedy policy of the table `around[s, a]`; by default the
    fixed point of random actions, what the standard agent learns with the presets.

    Which states an episode reaches late, and so the perceived chance of a timeout in each,
    depends on the behaviour: epsilon = 1 is random actions (the presets), epsilon = 0 follows
    the greedy policy only. The greedy policy is held fixed rather than followed to a
    self-consistent pair: in the Two-Goal Gridworld at T=3 "the behaviour epsilon-greedy
    around its own fixed point's greedy policy" cycles for epsilon < 1.
    """
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
    if around is None:
        around = time_unaware_fixed_point(model, uniform_policy(model), time_limit, gamma)
    behaviour = epsilon_greedy(around, epsilon)
    q = time_unaware_fixed_point(model, behaviour, time_limit, gamma)
    return BehaviourFixedPoint(q, behaviour)


AtTruncation = Literal["stop", "bootstrap", "reset"]
AT_TRUNCATION: tuple[AtTruncation, ...] = ("stop", "bootstrap", "reset")


def time_unaware_lambda_values(
    model: TabularModel,
    behaviour: np.ndarray,
    time_limit: int,
    gamma: float,
    lam: float,
    at_truncation: AtTruncation,
    tol: float = 1e-12,
    max_iterations: int = 1_000_000,
) -> np.ndarray:
    """V(s) that a time-unaware learner of lambda-returns converges to under `behaviour`.

    Its target from s with tau steps left is the lambda-return, whose expectation given V is
        G[tau, s] = R(s) + gamma sum_s2 P(s2 | s) ((1 - lam) V(s2) + lam G[tau - 1, s2]),
    nothing after a termination (equations 4 and 6 agree there). At the last step, tau = 1,
    `at_truncation` says what follows the timeout:
        "stop":      nothing, G[1, s] = R(s) (equation 4: the standard agent);
        "bootstrap": the final state's value, R(s) + gamma sum_s2 P(s2 | s) V(s2) (equation 6);
        "reset":     the next episode, as if it went on from a reset state s0 ~ start:
                     R(s) + gamma sum_s0 start(s0) ((1 - lam) V(s0) + lam G[T, s0]).
    Each state's value is its targets' mean over the visits, V(s) = sum_tau d[tau, s]
    G[tau, s] / sum_tau d[tau, s] (`visit_distribution`). lam = 0 is TD(0) (for "stop", the
    `time_unaware_fixed_point` of a policy), lam = 1 Monte Carlo; with "bootstrap" every lam
    gives the time-unlimited value of the policy.
    """
    if at_truncation not in AT_TRUNCATION:
        raise ValueError(f"at_truncation must be one of {', '.join(AT_TRUNCATION)}")
    if not 0.0 <= lam <= 1.0:
        raise ValueError(f"lam must be in [0, 1], got {lam}")
    going_on = np.einsum("sa,sat->st", behaviour, _continuation(model))
    reward = (behaviour * model.expected_rewards).sum(-1)
    visits = visit_distribution(model, behaviour, time_limit)[1:]  # rows tau = 1..T
    visited = visits.sum(0)
    weights = visits / np.where(visited > 0, visited, 1.0)
    v = np.zeros(model.n_states)
    targets = np.zeros((time_limit, model.n_states))  # G[tau, s] in row tau - 1
    for _ in range(max_iterations):
        previous = targets
        targets = np.empty_like(previous)
        if at_truncation == "stop":
            targets[0] = reward
        elif at_truncation == "bootstrap":
            targets[0] = reward + gamma * going_on @ v
        else:
            next_episode = model.start @ ((1 - lam) * v + lam * previous[-1])
            targets[0] = reward + gamma * going_on.sum(-1) * next_episode
        for row in range(1, time_limit):
            targets[row] = reward + gamma * going_on @ ((1 - lam) * v + lam * targets[row - 1])
        updated = np.where(visited > 0, (weights * targets).sum(0), 0.0)
        if np.abs(updated - v).max() < tol and np.abs(targets - previous).max() < tol:
            return updated
        v = updated
    raise NotConverged("the time-unaware lambda-return fixed point did not converge")


def uniform_policy(model: TabularModel) -> np.ndarray:
    return np.full((model.n_states, model.n_actions), 1.0 / model.n_actions)


@dataclass(frozen=True)
class StochasticOptimum:
    p_jump: float
    value: float


def last_moment_time_unaware_return(
    model: TabularModel, time_limit: int, gamma: float, p_jump: float | np.ndarray
) -> np.ndarray:
    """J(p): the expected return of jumping from A with probability p at every step, the
    only policies an agent that cannot see the time has (section 2.1); at T=3, gamma=1,
    J(p) = -2 p^2 + p^3."""
    from tl_core.envs.last_moment import JUMP, STATE_A

    p = np.asarray(p_jump, dtype=float)
    policy = np.zeros((*p.shape, model.n_states, model.n_actions))
    policy[..., :, 0] = 1.0
    policy[..., STATE_A, JUMP] = p
    policy[..., STATE_A, 1 - JUMP] = 1 - p
    values = evaluate_policy(model, policy, time_limit, gamma, time_aware=False)
    return start_value(model, values[..., -1, :])


def last_moment_time_unaware_optimum(
    model: TabularModel, time_limit: int, gamma: float, resolution: int = 20_001
) -> StochasticOptimum:
    """The best P(jump) in state A for an agent that cannot see the time (section 2.1).

    Time-unaware, the agent can only randomise. It searches a fine grid of probabilities and
    refines around the best one; at T=2, gamma=1 the optimum is 0.5 (value 0.25) and for T>2
    it is never to jump.
    """
    values = functools.partial(last_moment_time_unaware_return, model, time_limit, gamma)
    grid = np.linspace(0.0, 1.0, resolution)
    returns = values(grid)
    best = int(np.argmax(returns))
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, resolution - 1)]
    fine = np.linspace(low, high, 2001)
    fine_returns = values(fine)
    i = int(np.argmax(fine_returns))
    if fine_returns[i] > returns[best] + 1e-15:
        return StochasticOptimum(float(fine[i]), float(fine_returns[i]))
    return StochasticOptimum(float(grid[best]), float(returns[best]))


@dataclass(frozen=True)
class StationaryOptimum:
    """A time-unaware stochastic policy[s, a], its values V[tau, s] under the time limit and
    its expected return from the start distribution (equation 2)."""

    policy: np.ndarray
    values: np.ndarray
    value: float
    iterations: int


def stationary_policy_gradient(
    model: TabularModel, policy: np.ndarray, time_limit: int, gamma: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact policy gradient of a time-unaware `policy[s, a]` under the time limit.

    With Q[tau, s, a] = R(s, a) + gamma sum_s2 P(s2 | s, a) V[tau - 1, s2] (equation 2), the
    start-state objective J = sum_s0 start(s0) V[T, s0] has, for softmax preferences theta,
        dJ / dtheta[s, a] = sum_tau gamma^(T - tau) d[tau, s] pi(a | s) A[tau, s, a],
    with d the visit distribution (`visit_distribution`) and A = Q - V. Returns the
    visit-weighted advantage A_rho[s, a] = sum_tau gamma^(T - tau) d[tau, s] A[tau, s, a] /
    rho(s), the weights rho(s) = sum_tau gamma^(T - tau) d[tau, s], and V[tau, s].
    """
    values = evaluate_policy(model, policy, time_limit, gamma, time_aware=False)
    q = model.expected_rewards + gamma * np.einsum("sat,kt->ksa", _continuation(model), values)
    advantages = q[:-1] - values[1:, :, None]  # row k: tau = k + 1
    visits = visit_distribution(model, policy, time_limit)[1:]
    discount = gamma ** (time_limit - np.arange(1, time_limit + 1))
    weighted = (discount[:, None] * visits)[..., None] * advantages
    rho = (discount[:, None] * visits).sum(0)
    mean_advantage = weighted.sum(0) / np.where(rho > 0, rho, 1.0)[:, None]
    return mean_advantage, rho, values


def best_stationary_policy(
    model: TabularModel,
    time_limit: int,
    gamma: float,
    step: float = 1.0,
    tol: float = 1e-10,
    max_iterations: int = 5_000,
    starts: tuple[np.ndarray, ...] | None = None,
) -> StationaryOptimum:
    """The best stochastic time-unaware policy for the time-limited objective (equation 2), as
    found by exact natural policy gradient ascent on softmax preferences.

    What a time-unaware policy-gradient learner (REINFORCE without the time) converges to: the
    policy pi(a | s), the same at every remaining time, with the largest expected return from
    the start distribution. Each iteration evaluates the policy exactly by finite-horizon
    dynamic programming over the remaining time and moves theta[s, a] by `step` times the
    visit-weighted advantage (`stationary_policy_gradient`), the natural gradient of a
    tabular softmax policy. It stops at a stationary point (no gradient term above `tol`),
    when an iteration gains less than `tol` of return, or after `max_iterations`.

    Limits: J is not concave in the policy, so this is a local optimum; it starts from the
    uniform policy and from each of `starts` (policies[s, a]; by default the greedy policies
    of the time-limited optimum at the first step and of the time-unlimited optimum, softened)
    and keeps the best. Deterministic optima are approached, never reached (theta grows
    without bound): their value is met to within `tol`-sized terms. States never visited
    keep their start. At T=2, gamma=1 in the Last Moment problem it finds P(jump) = 0.5,
    value 0.25, as `last_moment_time_unaware_optimum` does by grid search.
    """
    if starts is None:
        uniform = uniform_policy(model)
        candidates = [backward_induction(model, time_limit, gamma)[time_limit]]
        with np.errstate(all="ignore"), contextlib.suppress(NotConverged):
            candidates.append(value_iteration(model, min(gamma, 0.999)))
        starts = tuple(0.5 * uniform + 0.5 * greedy(q) for q in candidates)
    best: StationaryOptimum | None = None
    for start in (uniform_policy(model), *starts):
        found = _ascend(model, time_limit, gamma, np.log(start), step, tol, max_iterations)
        if best is None or found.value > best.value:
            best = found
    assert best is not None
    return best


def _ascend(model, time_limit, gamma, preferences, step, tol, max_iterations):
    previous = -np.inf
    iteration = 0
    while iteration < max_iterations:
        iteration += 1
        policy = np.exp(preferences - preferences.max(-1, keepdims=True))
        policy /= policy.sum(-1, keepdims=True)
        advantage, rho, values = stationary_policy_gradient(model, policy, time_limit, gamma)
        value = float(start_value(model, values[time_limit]))
        # the vanilla gradient's terms: all vanish at a stationary point
        if np.abs(rho[:, None] * policy * advantage).max() < tol or value - previous < tol:
            break
        previous = value
        preferences = preferences + step * advantage
    return StationaryOptimum(policy, values, value, iteration)

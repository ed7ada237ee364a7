"""The Queue of Cars (section 2.3, Fig. 2): P(dangerous) over (remaining time, slot), the
time-limited optimum, how well an agent's choices agree with it, and what each policy is worth.

Every array here is indexed [tau - 1, slot] for remaining time tau = 1..T and the queue's
slots 0..8; `p_dangerous` is the probability of overtaking.

The returns are exact (dynamic programming, `tl_core.exact`): `expected_return` of any policy,
`optimum_return` of the time-limited one, and `best_time_unaware`, the most a policy that
cannot see the time can get. The gap between the last two is section 2.3's point: without the
remaining time an agent "can only learn a fixed combination of dangerous and safe actions".
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tl_core import exact
from tl_core.envs.queue_of_cars import DANGEROUS, N_SLOTS, SAFE, queue_of_cars_model
from tl_core.time_limits import remaining_time_feature

TIE = 1e-9  # Q values closer than this are equal: the optimum has no preference
CLEAR_ADVANTAGE = 0.01  # the agreement counts only cells where the optimum clearly prefers
# The gradient ascent of `best_time_unaware`
FINITE_DIFFERENCE = 1e-6  # the return is a polynomial in p: central differences err by ~h**2
ARMIJO = 1e-4  # the share of the gradient's predicted gain a step must achieve
STATIONARY = 1e-12  # a projected step that moves p less than this ends the ascent


@functools.lru_cache(maxsize=64)
def optimal_q(time_limit: int, gamma: float) -> np.ndarray:
    """Q[tau, slot, action] of the time-limited optimum (backward induction, equation 3)."""
    q = exact.backward_induction(queue_of_cars_model(), time_limit, gamma)
    q.setflags(write=False)
    return q


@functools.lru_cache(maxsize=64)
def optimum_p_dangerous(time_limit: int, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """(P(dangerous), hopeless) of the optimum.

    The optimum overtakes where the dangerous action is worth strictly more; where both are
    worth the same (the exit cannot be reached in the time left) it has no preference.
    """
    q = optimal_q(time_limit, gamma)[1:, :N_SLOTS]
    dangerous, safe = q[..., DANGEROUS], q[..., SAFE]
    p = (dangerous > safe + TIE).astype(float)
    hopeless = np.abs(dangerous - safe) <= TIE
    p.setflags(write=False)
    hopeless.setflags(write=False)
    return p, hopeless


def table_p_dangerous(table: np.ndarray, time_aware: bool, time_limit: int) -> np.ndarray:
    """The greedy P(dangerous) of a Q table: 0 or 1."""
    q = np.asarray(table)
    if time_aware:
        q = q[1 : time_limit + 1, :N_SLOTS]
    else:
        q = np.broadcast_to(q[None, :N_SLOTS], (time_limit, N_SLOTS, q.shape[-1]))
    return (q[..., DANGEROUS] > q[..., SAFE]).astype(float)


def policy_p_dangerous(policy, time_limit: int, time_aware: bool) -> np.ndarray:
    """P(dangerous) of a PPO policy (anything with `probabilities_of(observations)`).

    The policy sees the one-hot slot and, time-aware, the remaining-time feature of the step
    with tau steps left.
    """
    n_states = N_SLOTS + 2
    slots = np.eye(n_states, dtype=np.float32)[:N_SLOTS]
    out = np.zeros((time_limit, N_SLOTS))
    for tau in range(1, time_limit + 1):
        obs = slots
        if time_aware:
            feature = remaining_time_feature(time_limit - tau, time_limit)
            obs = np.hstack([slots, np.full((N_SLOTS, 1), feature, dtype=np.float32)])
        out[tau - 1] = policy.probabilities_of(obs)[:, DANGEROUS]
    return out


def snapshot_p_dangerous(arrays: dict[str, Any], time_aware: bool, time_limit: int) -> np.ndarray:
    """P(dangerous) of a run's snapshot: a Q table ("q") or a PPO policy's arrays."""
    if "q" in arrays:
        return table_p_dangerous(arrays["q"], time_aware, time_limit)
    from tl_core.agents.policy import NumpyActorCritic

    return policy_p_dangerous(NumpyActorCritic.from_arrays(arrays), time_limit, time_aware)


def agreement(p_dangerous: np.ndarray, time_limit: int, gamma: float) -> float:
    """Share of the judged cells where the agent overtakes (P(dangerous) > 0.5) exactly when
    the optimum does. Judged: reachable (slot <= elapsed steps, from slot 0) and with a clear
    optimum (advantage over `CLEAR_ADVANTAGE`)."""
    return float(np.mean(_agreeing_cells(p_dangerous, time_limit, gamma)))


def judged_cells(time_limit: int, gamma: float) -> int:
    """How many cells `agreement` judges."""
    return len(_agreeing_cells(np.zeros((time_limit, N_SLOTS)), time_limit, gamma))


def _agreeing_cells(p_dangerous: np.ndarray, time_limit: int, gamma: float) -> list[bool]:
    q = optimal_q(time_limit, gamma)
    cells = []
    for tau in range(1, time_limit + 1):
        for slot in range(N_SLOTS):
            advantage = q[tau, slot, DANGEROUS] - q[tau, slot, SAFE]
            if slot <= time_limit - tau and abs(advantage) > CLEAR_ADVANTAGE:
                cells.append(bool((p_dangerous[tau - 1, slot] > 0.5) == (advantage > 0)))
    return cells


def expected_return(p_dangerous: np.ndarray, time_limit: int, gamma: float) -> float:
    """The exact expected discounted return from the start (slot 0, T steps left) of the
    policy that overtakes with probability `p_dangerous[tau - 1, slot]` (equation 2).

    A time-unaware policy is one whose rows are all equal; a single row of N_SLOTS
    probabilities is taken to be one (it is broadcast to every tau).
    """
    p = np.asarray(p_dangerous, dtype=float)
    if p.ndim not in (1, 2) or p.shape[-1] != N_SLOTS:
        raise ValueError(f"p_dangerous must be (T, {N_SLOTS}) or ({N_SLOTS},), got {p.shape}")
    if p.ndim == 2 and p.shape[0] != time_limit:
        raise ValueError(f"p_dangerous has {p.shape[0]} rows for T={time_limit}")
    if not np.all((p >= 0) & (p <= 1)):
        raise ValueError("p_dangerous must lie in [0, 1]")
    return float(_returns(np.broadcast_to(p, (time_limit, N_SLOTS)), time_limit, gamma))


def optimum_return(time_limit: int, gamma: float) -> float:
    """The time-limited optimum's return: max_a Q*[T, start, a] of backward induction."""
    q = optimal_q(time_limit, gamma)
    return float(exact.start_value(queue_of_cars_model(), q[time_limit].max(-1)))


@dataclass(frozen=True)
class TimeUnawareBest:
    """The best policies that cannot see the remaining time: P(dangerous) per slot and its
    exact return. `deterministic` is the best of the 2**9 one-action-per-slot policies;
    `stochastic` is the best over [0, 1]**9, found by gradient ascent on the exact return.

    Without the time the slots are interchangeable: every slot has the same dynamics and the
    return depends only on the total number of steps, so only how many slots overtake
    matters. `deterministic_ties` counts the policies as good as `deterministic_p`, which is
    the one of them that overtakes nearest the exit.
    """

    deterministic_p: tuple[float, ...]
    deterministic_return: float
    deterministic_ties: int
    stochastic_p: tuple[float, ...]
    stochastic_return: float


@functools.lru_cache(maxsize=16)
def best_time_unaware(time_limit: int, gamma: float) -> TimeUnawareBest:
    """The most a time-unaware agent can get (section 2.3: it "can only learn a fixed
    combination of dangerous and safe actions based on the position")."""
    candidates = _all_deterministic_time_unaware()
    returns = _time_unaware_returns(candidates, time_limit, gamma)
    ties = np.flatnonzero(returns >= returns.max() - TIE)
    best = ties[np.argmax(candidates[ties] @ np.arange(N_SLOTS))]
    deterministic = candidates[best]
    starts = [
        deterministic,
        np.full(N_SLOTS, 0.5),
        optimum_p_dangerous(time_limit, gamma)[0].mean(0),
    ]
    ascents = [_projected_gradient_ascent(p, time_limit, gamma) for p in starts]
    stochastic, stochastic_value = max(ascents, key=lambda found: found[1])
    return TimeUnawareBest(
        deterministic_p=tuple(float(x) for x in deterministic),
        deterministic_return=float(returns[best]),
        deterministic_ties=len(ties),
        stochastic_p=tuple(float(x) for x in stochastic),
        stochastic_return=stochastic_value,
    )


def seed_spread(per_seed_p: Sequence[np.ndarray]) -> dict[str, float | int]:
    """How much the seeds' policies differ (Fig. 2: standard PPO "learns various suboptimal
    strategies depending on the initialization seeds").

    - "seeds": how many policies were given (all of one shape, e.g. [tau - 1, slot]).
    - "mean_std_p_dangerous": the standard deviation across seeds of P(dangerous) in each
      cell, averaged over the cells; 0 when every seed learned the same policy.
    - "distinct_greedy_patterns": how many different greedy choices (P(dangerous) > 0.5 in
      every cell) the seeds make; for time-unaware policies, how many per-slot patterns.
    """
    if len(per_seed_p) == 0:
        raise ValueError("no seeds")
    stacked = np.stack([np.asarray(p, dtype=float) for p in per_seed_p])
    patterns = {tuple((p > 0.5).ravel()) for p in stacked}
    return {
        "seeds": len(stacked),
        "mean_std_p_dangerous": float(stacked.std(axis=0).mean()),
        "distinct_greedy_patterns": len(patterns),
    }


def _returns(p_dangerous: np.ndarray, time_limit: int, gamma: float) -> np.ndarray:
    """Exact returns of a batch of policies `p_dangerous[..., tau - 1, slot]`."""
    model = queue_of_cars_model()
    batch = p_dangerous.shape[:-2]
    policy = np.zeros((*batch, time_limit + 1, model.n_states, model.n_actions))
    policy[..., SAFE] = 1.0  # row 0 and the terminal states: never acted in
    policy[..., 1:, :N_SLOTS, DANGEROUS] = p_dangerous
    policy[..., 1:, :N_SLOTS, SAFE] = 1.0 - p_dangerous
    values = exact.evaluate_policy(model, policy, time_limit, gamma, time_aware=True)
    return exact.start_value(model, values[..., time_limit, :])


def _time_unaware_returns(p: np.ndarray, time_limit: int, gamma: float) -> np.ndarray:
    """Exact returns of a batch of time-unaware policies `p[..., slot]`."""
    every_tau = np.broadcast_to(p[..., None, :], (*p.shape[:-1], time_limit, N_SLOTS))
    return _returns(every_tau, time_limit, gamma)


def _all_deterministic_time_unaware() -> np.ndarray:
    """The 2**9 policies with one action per slot, as P(dangerous) rows of 0s and 1s."""
    index = np.arange(2**N_SLOTS)
    return ((index[:, None] >> np.arange(N_SLOTS)) & 1).astype(float)


def _return_gradient(p: np.ndarray, time_limit: int, gamma: float) -> np.ndarray:
    """d return / d p[slot] of a time-unaware policy, by central differences (one batch).

    The return is a polynomial in p, defined beyond [0, 1] too, so the differences may step
    outside it at the bounds.
    """
    shifts = FINITE_DIFFERENCE * np.eye(N_SLOTS)
    returns = _time_unaware_returns(np.concatenate([p + shifts, p - shifts]), time_limit, gamma)
    return (returns[:N_SLOTS] - returns[N_SLOTS:]) / (2 * FINITE_DIFFERENCE)


def _projected_gradient_ascent(
    start: np.ndarray, time_limit: int, gamma: float, max_iterations: int = 5_000
) -> tuple[np.ndarray, float]:
    """A local maximum of the exact return over [0, 1]**9: ascend the gradient, project onto
    the box, and halve the step until it gains (Armijo backtracking)."""
    p = np.clip(np.asarray(start, dtype=float), 0.0, 1.0)
    value = float(_time_unaware_returns(p, time_limit, gamma))
    step = 1.0
    for _ in range(max_iterations):
        gradient = _return_gradient(p, time_limit, gamma)
        while True:
            candidate = np.clip(p + step * gradient, 0.0, 1.0)
            candidate_value = float(_time_unaware_returns(candidate, time_limit, gamma))
            if candidate_value >= value + ARMIJO * gradient @ (candidate - p):
                break
            step /= 2
        moved = np.abs(candidate - p).max()
        p, value = candidate, candidate_value
        if moved < STATIONARY:
            break
        step *= 2
    return p, value

"""The Queue of Cars (section 2.3, Fig. 2): P(dangerous) over (remaining time, slot), the
time-limited optimum, and how well an agent's choices agree with it.

Every array here is indexed [tau - 1, slot] for remaining time tau = 1..T and the queue's
slots 0..8; `p_dangerous` is the probability of overtaking.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from tl_core import exact
from tl_core.envs.queue_of_cars import DANGEROUS, N_SLOTS, SAFE, queue_of_cars_model
from tl_core.time_limits import remaining_time_feature

TIE = 1e-9  # Q values closer than this are equal: the optimum has no preference
CLEAR_ADVANTAGE = 0.01  # the agreement counts only cells where the optimum clearly prefers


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

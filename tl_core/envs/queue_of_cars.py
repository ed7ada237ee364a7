"""The Queue of Cars problem (section 2.3 and Fig. 2 of the paper).

The agent's car waits in a queue, 9 slots from the exit (slots 0..8 are non-terminal; the agent
starts in slot 0). "safe" stays in the queue: advance one slot with probability 0.5, else stay.
"dangerous" overtakes: advance with probability 0.8, collide with the oncoming traffic with
probability 0.1 (terminal, reward 0), stay with probability 0.1. Reaching the exit is terminal
with reward 1.

The paper does not give T. The default T=15 makes the time-limited optimum depend on the
remaining time in every slot: with time to spare the safe action wins, near the limit the
dangerous one does (`tests/test_envs.py` checks this against backward induction).
"""

from __future__ import annotations

import numpy as np

from tl_core.envs.tabular import TabularEnv, TabularModel

N_SLOTS = 9
EXIT = N_SLOTS
CRASHED = N_SLOTS + 1
SAFE, DANGEROUS = 0, 1
SAFE_ADVANCE = 0.5
DANGEROUS_ADVANCE, DANGEROUS_COLLIDE = 0.8, 0.1


def queue_of_cars_model(n_slots: int = N_SLOTS) -> TabularModel:
    n_states = n_slots + 2
    exit_state, crashed = n_slots, n_slots + 1
    transitions = np.zeros((n_states, 2, n_states))
    rewards = np.zeros((n_states, 2, n_states))
    for slot in range(n_slots):
        ahead = slot + 1  # the exit when slot is the last one
        transitions[slot, SAFE, ahead] += SAFE_ADVANCE
        transitions[slot, SAFE, slot] += 1 - SAFE_ADVANCE
        transitions[slot, DANGEROUS, ahead] += DANGEROUS_ADVANCE
        transitions[slot, DANGEROUS, crashed] += DANGEROUS_COLLIDE
        transitions[slot, DANGEROUS, slot] += 1 - DANGEROUS_ADVANCE - DANGEROUS_COLLIDE
    rewards[:n_slots, :, exit_state] = 1.0
    transitions[exit_state, :, exit_state] = 1.0
    transitions[crashed, :, crashed] = 1.0
    terminal = np.zeros(n_states, dtype=bool)
    terminal[[exit_state, crashed]] = True
    start = np.zeros(n_states)
    start[0] = 1.0
    names = (*tuple(f"slot {i}" for i in range(n_slots)), "exit", "crashed")
    return TabularModel(
        transitions=transitions,
        rewards=rewards,
        terminal=terminal,
        start=start,
        state_names=names,
        action_names=("safe", "dangerous"),
    )


class QueueOfCarsEnv(TabularEnv):
    default_time_limit = 15
    default_gamma = 0.99

    def __init__(self, n_slots: int = N_SLOTS, render_mode: str | None = None) -> None:
        if n_slots < 1:
            raise ValueError(f"n_slots must be at least 1, got {n_slots}")
        super().__init__(queue_of_cars_model(n_slots), render_mode)

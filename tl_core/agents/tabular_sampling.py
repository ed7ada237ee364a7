"""What the tabular learners share: the table row a state is read from, and sampling the
environment's exact model with given uniforms, for many episodes at once.

Both `tl_core.agents.qlearning` and `tl_core.agents.reinforce` index their tables the same
way: a time-aware table has one row per remaining time (the v(s, T - t) of equation 3), a
time-unaware one a single row.
"""

from __future__ import annotations

import numpy as np

from tl_core.envs.tabular import TabularModel
from tl_core.time_limits import remaining_steps


def table_times(time_limit: int, time_aware: bool) -> int:
    """How many rows a table has along its time axis: T + 1 (TA, row 0 for no time left) or 1."""
    return time_limit + 1 if time_aware else 1


def table_row(elapsed, time_limit: int, time_aware: bool) -> np.ndarray:
    """The row a state is read from: the remaining time T - t for a TA agent, always 0
    otherwise."""
    if time_aware:
        return remaining_steps(elapsed, time_limit)
    return np.zeros_like(np.asarray(elapsed))


class ModelSampler:
    """Draws starts and transitions of a `TabularModel` from uniforms in [0, 1)."""

    def __init__(self, model: TabularModel) -> None:
        self.model = model
        self._cumulative = np.cumsum(model.transitions, axis=-1)
        self._start_cumulative = np.cumsum(model.start)
        self._next_state = model.transitions.argmax(-1) if model.is_deterministic else None

    def start(self, u: np.ndarray) -> np.ndarray:
        states = np.searchsorted(self._start_cumulative, u, side="right")
        return np.minimum(states, self.model.n_states - 1)

    def transition(self, state: np.ndarray, action: np.ndarray, u: np.ndarray) -> np.ndarray:
        if self._next_state is not None:
            return self._next_state[state, action]
        cumulative = self._cumulative[state, action]
        states = (cumulative <= u[..., None]).sum(-1)
        return np.minimum(states, self.model.n_states - 1)

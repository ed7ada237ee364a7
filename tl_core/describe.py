"""Turn Q tables (learned or exact) into the plain structures the CLI, store and views share.

One function per shape of answer, used by `tl solve` and `tl train` alike, so an exact answer
and a learned one always come with the same keys:

- gridworlds: `values` (rows, row 0 at the top, goals 0, walls None) and `policy` (action
  names, None for goals and walls); time-aware tables add `values_by_remaining` and
  `policy_by_remaining`, keyed by the remaining time "1".."T".
- the Last Moment problem: `p_jump_by_remaining` (`tl_core.analysis.last_moment`).
- every table: `q` (the table itself, nested lists) for exact comparisons.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tl_core.envs.tabular import TabularModel


def _grid(model: TabularModel, per_state: list[Any], goal_value: Any) -> list[list[Any]]:
    assert model.grid_shape is not None
    rows, cols = model.grid_shape
    out = []
    for r in range(rows):
        row = []
        for c in range(cols):
            s = r * cols + c
            if model.blocked is not None and model.blocked[s]:
                row.append(None)
            elif model.terminal[s]:
                row.append(goal_value)
            else:
                row.append(per_state[s])
        out.append(row)
    return out


def grid_values(model: TabularModel, values: np.ndarray) -> list[list[float | None]]:
    return _grid(model, [round(float(v), 6) for v in values], 0.0)


def grid_policy(model: TabularModel, q: np.ndarray) -> list[list[str | None]]:
    names = [model.action_names[a] for a in q.argmax(-1)]
    return _grid(model, names, None)


def describe_tables(
    model: TabularModel,
    q: np.ndarray,
    time_aware: bool,
    values: np.ndarray | None = None,
    p_jump: np.ndarray | None = None,
) -> dict[str, Any]:
    """The shared keys for a table Q[s, a] (time-unaware) or Q[tau, s, a] (time-aware).

    `values[..., s]` defaults to the greedy values max_a Q; pass the seed-average of each
    seed's greedy values for learned tables. `p_jump` (per remaining time 1..T, or a scalar)
    overrides the greedy jump probability of the Last Moment problem, for stochastic policies.
    """
    if values is None:
        values = q.max(-1)
    out: dict[str, Any] = {}
    if time_aware:
        time_limit = q.shape[0] - 1
        out["q_by_remaining"] = {
            str(tau): q[tau].round(6).tolist() for tau in range(1, time_limit + 1)
        }
    else:
        out["q"] = q.round(6).tolist()
    if model.grid_shape is not None:
        if time_aware:
            out["values"] = grid_values(model, values[-1])
            out["policy"] = grid_policy(model, q[-1])
            out["values_by_remaining"] = {
                str(tau): grid_values(model, values[tau]) for tau in range(1, q.shape[0])
            }
            out["policy_by_remaining"] = {
                str(tau): grid_policy(model, q[tau]) for tau in range(1, q.shape[0])
            }
        else:
            out["values"] = grid_values(model, values)
            out["policy"] = grid_policy(model, q)
    else:
        out["values"] = (values[-1] if time_aware else values).round(6).tolist()
        greedy = q.argmax(-1)
        if time_aware:
            out["policy_by_remaining"] = {
                str(tau): [model.action_names[a] for a in greedy[tau]]
                for tau in range(1, q.shape[0])
            }
        else:
            out["policy"] = [model.action_names[a] for a in greedy]
    return out

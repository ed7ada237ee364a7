"""The terminal-at-limit probe of `tl probe`: the episode terminates on the step the time
limit is reached, so `terminated` and `truncated` are both set.

Under its default limit (`episode_length`) every episode ends with both flags: an
environmental termination, at which nothing may be bootstrapped (equations 4 and 6). The
observation is constant (a hidden step count drives the end), so a learner that bootstraps
whenever `truncated` is set converges to r / (1 - gamma) here, and a correct one to what it
learns when truncations are terminations.
"""

from __future__ import annotations

import numpy as np

from tl_core.envs.probe_base import PROBE_ACTIONS, ProbeEnv, same_for_every_action
from tl_core.envs.probe_constant import PROBE_REWARD
from tl_core.envs.tabular import TabularModel

EPISODE_LENGTH = 5


def probe_terminal_at_limit_model(
    reward: float = PROBE_REWARD, episode_length: int = EPISODE_LENGTH
) -> TabularModel:
    """A chain of `episode_length` steps whose last one enters a terminal state."""
    if episode_length < 1:
        raise ValueError(f"episode_length must be at least 1, got {episode_length}")
    n_states = episode_length + 1
    chain = np.eye(n_states, k=1)
    chain[-1, -1] = 1.0
    transitions, rewards = same_for_every_action(
        chain, np.full((n_states, n_states), reward), len(PROBE_ACTIONS)
    )
    start = np.zeros(n_states)
    start[0] = 1.0
    return TabularModel(
        transitions=transitions,
        rewards=rewards,
        terminal=np.arange(n_states) == episode_length,
        start=start,
        state_names=(*(f"step {k}" for k in range(episode_length)), "ended"),
        action_names=PROBE_ACTIONS,
    )


class ProbeTerminalAtLimitEnv(ProbeEnv):
    default_time_limit = EPISODE_LENGTH

    def __init__(
        self,
        reward: float = PROBE_REWARD,
        episode_length: int = EPISODE_LENGTH,
        render_mode: str | None = None,
    ) -> None:
        model = probe_terminal_at_limit_model(reward, episode_length)
        super().__init__(model, render_mode, observed_state=[0] * model.n_states)

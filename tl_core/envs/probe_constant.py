"""The constant probe of `tl probe`: one state, a constant reward, no termination.

The observation carries no time, so only the time limit ends an episode. A learner that
bootstraps at truncations values the state at r / (1 - gamma) whatever the limit; one that
treats them as terminations converges lower, to a value that depends on the limit (the
leakage of section 2.2); a time-aware one, to the time-limited return that falls with the
remaining time (equation 3).
"""

from __future__ import annotations

import numpy as np

from tl_core.envs.probe_base import PROBE_ACTIONS, ProbeEnv, same_for_every_action
from tl_core.envs.tabular import TabularModel

PROBE_REWARD = 0.1  # small: a Huber loss (delta = 1) stays quadratic on every TD error


def probe_constant_model(reward: float = PROBE_REWARD) -> TabularModel:
    transitions, rewards = same_for_every_action(
        np.ones((1, 1)), np.full((1, 1), reward), len(PROBE_ACTIONS)
    )
    return TabularModel(
        transitions=transitions,
        rewards=rewards,
        terminal=np.zeros(1, dtype=bool),
        start=np.ones(1),
        state_names=("s",),
        action_names=PROBE_ACTIONS,
    )


class ProbeConstantEnv(ProbeEnv):
    default_time_limit = 25

    def __init__(self, reward: float = PROBE_REWARD, render_mode: str | None = None) -> None:
        super().__init__(probe_constant_model(reward), render_mode)

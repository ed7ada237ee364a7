"""The last-state probe of `tl probe`: the first state and the others differ in value.

Every episode starts in A; its step pays `first_reward` and leads to B, where each step pays
`reward` and stays. Nothing terminates. At a truncation the final observation is B and the
reset observation is A, worth far more: a learner that bootstraps from the observation a
vector env returns after its autoreset (or whose GAE runs on into the next episode) values B
above r / (1 - gamma), which no correct treatment reaches.
"""

from __future__ import annotations

import numpy as np

from tl_core.envs.probe_base import PROBE_ACTIONS, ProbeEnv, same_for_every_action
from tl_core.envs.probe_constant import PROBE_REWARD
from tl_core.envs.tabular import TabularModel

STATE_A, STATE_B = 0, 1
FIRST_REWARD = 1.0


def probe_last_state_model(
    first_reward: float = FIRST_REWARD, reward: float = PROBE_REWARD
) -> TabularModel:
    transitions, rewards = same_for_every_action(
        np.array([[0.0, 1.0], [0.0, 1.0]]),
        np.array([[0.0, first_reward], [0.0, reward]]),
        len(PROBE_ACTIONS),
    )
    return TabularModel(
        transitions=transitions,
        rewards=rewards,
        terminal=np.zeros(2, dtype=bool),
        start=np.array([1.0, 0.0]),
        state_names=("A", "B"),
        action_names=PROBE_ACTIONS,
    )


class ProbeLastStateEnv(ProbeEnv):
    default_time_limit = 5

    def __init__(
        self,
        first_reward: float = FIRST_REWARD,
        reward: float = PROBE_REWARD,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(probe_last_state_model(first_reward, reward), render_mode)

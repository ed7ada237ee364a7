"""The calibration probe of `tl probe`: one observation, a constant reward, and a random
environmental termination at a known rate.

Each step ends the episode with probability p (`terminated=True`); the time limit is long
enough never to matter. The value is r / (1 - gamma (1 - p)) for every correct learner, with
or without time-awareness or bootstrapping at truncations. It reads the learner's reward
scale and effective discount, and catches a learner that bootstraps at real terminations:
the state after a termination looks like the state before it, so such a learner converges
to r / (1 - gamma) instead.
"""

from __future__ import annotations

import numpy as np

from tl_core.envs.probe_base import PROBE_ACTIONS, ProbeEnv, same_for_every_action
from tl_core.envs.probe_constant import PROBE_REWARD
from tl_core.envs.tabular import TabularModel

ON, ENDED = 0, 1
TERMINATION_PROBABILITY = 0.2


def probe_calibration_model(
    reward: float = PROBE_REWARD, termination_probability: float = TERMINATION_PROBABILITY
) -> TabularModel:
    if not 0.0 < termination_probability < 1.0:
        raise ValueError(
            f"termination_probability must be in (0, 1), got {termination_probability}"
        )
    p = termination_probability
    transitions, rewards = same_for_every_action(
        np.array([[1 - p, p], [0.0, 1.0]]), np.full((2, 2), reward), len(PROBE_ACTIONS)
    )
    return TabularModel(
        transitions=transitions,
        rewards=rewards,
        terminal=np.array([False, True]),
        start=np.array([1.0, 0.0]),
        state_names=("on", "ended"),
        action_names=PROBE_ACTIONS,
    )


class ProbeCalibrationEnv(ProbeEnv):
    default_time_limit = 50  # reached with probability 0.8 ** 50, about 1e-5

    def __init__(
        self,
        reward: float = PROBE_REWARD,
        termination_probability: float = TERMINATION_PROBABILITY,
        render_mode: str | None = None,
    ) -> None:
        model = probe_calibration_model(reward, termination_probability)
        super().__init__(model, render_mode, observed_state=(0, 0))

"""The teacher's solution to assignment B (lessons/assignments/reset_obs_ppo/): bootstrap from
the final observation, not from the reset one.

    python -m lessons.assignments.grade reset_obs_ppo --solution
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from lessons.assignments.reset_obs_ppo.ppo import VectorEnvPPO


class FinalObservationPPO(VectorEnvPPO):
    def reached(self, observations: np.ndarray, infos: dict) -> np.ndarray:
        # under SAME_STEP an env whose episode ended has already been reset: `observations`
        # holds the next episode's first observation, and the one its last step reached is
        # in infos["final_obs"] (where infos["_final_obs"] is true)
        reached = observations.copy()
        if "_final_obs" in infos:
            ended = infos["_final_obs"]
            reached[ended] = np.stack(infos["final_obs"][ended])
        return reached


def make_agent(env: gym.Env, gamma: float) -> FinalObservationPPO:
    return FinalObservationPPO(env, gamma)

"""The teacher's solution to assignment A (lessons/assignments/peb_dqn/): the starter's DQN
with partial-episode bootstrapping.

    python -m lessons.assignments.grade peb_dqn --solution
"""

from __future__ import annotations

import gymnasium as gym

from lessons.assignments.peb_dqn.dqn import DQN
from tl_core.time_limits import bootstraps


class PEBDQN(DQN):
    def bootstrap_mask(self, terminated: bool, truncated: bool) -> float:
        # equation 6: the target stops only at an environmental termination; at a time-limit
        # truncation it goes on from the value of the last state, the next_obs that the step
        # returned (the project's own rule, tl_core.time_limits.bootstraps)
        return float(bootstraps(terminated, truncated, peb=True))


def make_agent(env: gym.Env, gamma: float) -> PEBDQN:
    return PEBDQN(env, gamma)

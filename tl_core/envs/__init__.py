"""The project's environments, registered with Gymnasium as tl/<Name>-v0 on import.

Each environment is one file; adding one is that file plus one line in `ENVIRONMENTS`.
The time limit is Gymnasium's `TimeLimit`: `gymnasium.make(id, max_episode_steps=N)`.
"""

from __future__ import annotations

import gymnasium as gym

# id -> (entry point, default time limit)
ENVIRONMENTS: dict[str, tuple[str, int]] = {
    "tl/LastMoment-v0": ("tl_core.envs.last_moment:LastMomentEnv", 3),
    "tl/TwoGoalGridworld-v0": ("tl_core.envs.two_goal_gridworld:TwoGoalGridworldEnv", 3),
    "tl/QueueOfCars-v0": ("tl_core.envs.queue_of_cars:QueueOfCarsEnv", 15),
    "tl/DifficultGridworld-v0": ("tl_core.envs.difficult_gridworld:DifficultGridworldEnv", 200),
    "tl/InfiniteCubePusher-v0": ("tl_core.envs.infinite_cube_pusher:InfiniteCubePusherEnv", 50),
    "tl/ProbeConstant-v0": ("tl_core.envs.probe_constant:ProbeConstantEnv", 25),
    "tl/ProbeCalibration-v0": ("tl_core.envs.probe_calibration:ProbeCalibrationEnv", 50),
    "tl/ProbeLastState-v0": ("tl_core.envs.probe_last_state:ProbeLastStateEnv", 5),
    "tl/ProbeTerminalAtLimit-v0": (
        "tl_core.envs.probe_terminal_at_limit:ProbeTerminalAtLimitEnv",
        5,
    ),
}


def register_all() -> None:
    for env_id, (entry_point, time_limit) in ENVIRONMENTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=time_limit)


register_all()

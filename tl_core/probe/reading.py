"""Reading a learner's value estimates along real episodes of a probe.

The probe's env is stepped as the learner would see it (under its `TimeLimit`, flat float
observations, the elapsed steps in `info`) and every seed's value is read at the first step
of each episode and at its last step before the limit. Actions are drawn at random: in a
probe they change nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tl_core.envs.factory import make_env
from tl_core.probe.probes import ProbeRun

EVAL_EPISODES = 3
EVAL_SEED = 123_456


@dataclass(frozen=True)
class Reading:
    """Per seed: the mean value at the first step, and at the last step before the limit
    (None where the run does not read it)."""

    first: np.ndarray
    last: np.ndarray | None


def read_values(trainee, run: ProbeRun) -> Reading:
    env = make_env(run.env_id, run.time_limit, time_aware=False)
    rng = np.random.default_rng(EVAL_SEED)
    firsts, lasts = [], []
    try:
        for episode in range(EVAL_EPISODES):
            observation, info = env.reset(seed=EVAL_SEED + episode)
            firsts.append(trainee.values(observation, info))
            if not run.reads_last_step:
                continue
            while True:
                if info["elapsed_steps"] == run.time_limit - 1:
                    lasts.append(trainee.values(observation, info))
                action = int(rng.integers(env.action_space.n))
                observation, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
    finally:
        env.close()
    last = np.mean(lasts, axis=0) if lasts else None
    return Reading(np.mean(firsts, axis=0), last)

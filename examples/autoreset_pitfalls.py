"""Time limits with Gymnasium's vector environments: the usual mistakes and their fixes.

Each `*_update` function is one step of tabular TD(0) value learning written the way a
training loop meets Gymnasium's autoreset: `NEXT_STEP` (the default) returns an episode's
true last observation, then spends the following step on the reset (its action ignored, its
reward 0, the next episode's first observation returned); `SAME_STEP` resets at once, returns
the next episode's first observation and keeps the last one in `infos["final_obs"]`.
`learn(mode, update)` runs one on the last-state probe (`tl/ProbeLastState-v0`: A pays 1
and leads to B, B pays 0.1 and stays; nothing terminates, episodes are cut at T), where the
value each one converges to is known exactly (`tl_core.exact`). The lesson "Pitfalls in your
own loop" shows these functions; its test runs them.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import tl_core.envs  # noqa: F401  (registers tl/ProbeLastState-v0)

Update = Callable[..., None]


def done_means_end_update(
    V, obs, rewards, next_obs, terminated, truncated, infos, reset, gamma, lr
):
    # WRONG: `done = terminated | truncated` takes each time-out for the end of the task
    # (and, under NEXT_STEP, learns the reset step's made-up move too)
    done = terminated | truncated
    target = rewards + gamma * (1 - done) * V[next_obs]
    V[obs] += lr * (target - V[obs])


def next_step_update(V, obs, rewards, next_obs, terminated, truncated, infos, reset, gamma, lr):
    # RIGHT under NEXT_STEP: at a time-out next_obs is the true last observation, so bootstrap
    # from it (stop only at a termination); the step after an episode's end is a reset step,
    # not a move of the agent's: skip it
    target = rewards + gamma * (1 - terminated) * V[next_obs]
    learn = ~reset
    V[obs[learn]] += lr * (target[learn] - V[obs[learn]])


def unmasked_reset_update(
    V, obs, rewards, next_obs, terminated, truncated, infos, reset, gamma, lr
):
    # WRONG under NEXT_STEP: bootstraps at time-outs, but also learns the reset step, a
    # "move" from the last observation to the next episode's first, with reward 0
    target = rewards + gamma * (1 - terminated) * V[next_obs]
    V[obs] += lr * (target - V[obs])


def reset_obs_update(V, obs, rewards, next_obs, terminated, truncated, infos, reset, gamma, lr):
    # WRONG under SAME_STEP: at a time-out next_obs is already the next episode's first
    # observation; bootstrapping from it values the last state by another episode's start
    target = rewards + gamma * (1 - terminated) * V[next_obs]
    V[obs] += lr * (target - V[obs])


def same_step_update(V, obs, rewards, next_obs, terminated, truncated, infos, reset, gamma, lr):
    # RIGHT under SAME_STEP: bootstrap from the true last observation, infos["final_obs"]
    last = next_obs.copy()
    if "_final_obs" in infos:
        ended = infos["_final_obs"]
        last[ended] = np.stack(infos["final_obs"][ended])
    target = rewards + gamma * (1 - terminated) * V[last]
    V[obs] += lr * (target - V[obs])


def learn(
    mode: AutoresetMode,
    update: Update,
    steps: int = 20_000,
    time_limit: int = 5,
    gamma: float = 0.9,
    lr: float = 0.02,
    seed: int = 0,
) -> np.ndarray:
    """V(A), V(B) after `steps` steps of one environment under `mode`, learned by `update`."""
    env = SyncVectorEnv(
        [lambda: gym.make("tl/ProbeLastState-v0", max_episode_steps=time_limit)],
        autoreset_mode=mode,
    )
    values = np.zeros(2)
    obs, _ = env.reset(seed=seed)
    reset = np.zeros(1, dtype=bool)  # under NEXT_STEP: whether this step is a reset step
    for _ in range(steps):
        next_obs, rewards, terminated, truncated, infos = env.step(np.zeros(1, dtype=np.int64))
        update(values, obs, rewards, next_obs, terminated, truncated, infos, reset, gamma, lr)
        reset = (terminated | truncated) if mode == AutoresetMode.NEXT_STEP else reset
        obs = next_obs
    env.close()
    return values

"""Build the environments a neural agent trains and is evaluated on.

`make_env` applies, in order: Gymnasium's `TimeLimit` (through `max_episode_steps`), a one-hot
encoding for Discrete observations, and for a time-aware agent the remaining-time feature
(`tl_core.time_limits.RemainingTimeObservation`, outside the `TimeLimit` it describes).
A seed group's environments are stepped together by `tl_core.envs.vector.GroupEnvs`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from tl_core.time_limits import RemainingTimeObservation


class OneHotObservation(gym.ObservationWrapper):
    """A Discrete observation as a one-hot float vector, for a network's input."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        assert isinstance(env.observation_space, gym.spaces.Discrete)
        self.n = int(env.observation_space.n)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (self.n,), dtype=np.float32)

    def observation(self, observation):
        encoded = np.zeros(self.n, dtype=np.float32)
        encoded[int(observation)] = 1.0
        return encoded


class EnvError(ValueError):
    """An environment that cannot be made or cannot be learned by the neural agents."""


def make_env(
    env_id: str,
    time_limit: int,
    time_aware: bool,
    env_kwargs: Mapping[str, Any] | None = None,
    render_mode: str | None = None,
) -> gym.Env:
    if time_limit < 1:
        raise EnvError(f"the time limit must be at least 1, got {time_limit}")
    try:
        options = dict(env_kwargs or {})
        if render_mode is not None:
            options["render_mode"] = render_mode
        env = gym.make(env_id, max_episode_steps=time_limit, **options)
    except gym.error.Error as error:
        raise EnvError(f"cannot make {env_id!r}: {error}") from None
    except (TypeError, ValueError) as error:
        raise EnvError(f"cannot make {env_id!r}: {error}") from None
    if isinstance(env.observation_space, gym.spaces.Discrete):
        env = OneHotObservation(env)
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise EnvError(f"{env_id} has a {space} observation; a flat Box or Discrete is needed")
    if not isinstance(env.action_space, gym.spaces.Box | gym.spaces.Discrete):
        raise EnvError(f"{env_id} has a {env.action_space} action space; Box or Discrete needed")
    if time_aware:
        env = RemainingTimeObservation(env, time_limit)
    return env


def tabular_model(env_id: str, env_kwargs: Mapping[str, Any] | None = None):
    """The exact model (transitions, rewards, terminal states) of a tabular environment."""
    from tl_core.envs.tabular import TabularEnv

    try:
        env = gym.make(env_id, **dict(env_kwargs or {}))
    except gym.error.Error as error:
        raise EnvError(f"unknown environment {env_id!r}") from error
    except (TypeError, ValueError) as error:
        raise EnvError(f"cannot make {env_id}: {error}") from None
    base = env.unwrapped
    if not isinstance(base, TabularEnv):
        raise EnvError(f"{env_id} is not a tabular environment")
    return base.model

"""The paper's two ideas, each in one small function that every agent calls.

Time-awareness (TA, section 2): the remaining time is part of the agent's input.
    - `remaining_time_feature`: the scalar the PPO agents get, +1 at reset, -1 at the limit.
    - `remaining_steps`: the integer T - t that indexes a tabular agent's value table
      (the v(s, T - t) of equation 3).
    - `RemainingTimeObservation`: the feature appended to a Box observation.

Partial-episode bootstrapping (PEB, section 3): at a time-limit truncation the target
bootstraps from the value of the last state; at an environmental termination it never does.
    - `bootstraps`: the one rule deciding whether a target continues from the next state.
    - `td_target`: the one-step target of equations 4 (standard, TA) and 6 (PEB).
    - `gae_advantages`: generalised advantage estimation with the same rule.

The standard agent of the paper (the 2018 baselines) treats a timeout as a termination:
it neither sees the time nor bootstraps at truncations.

`Switches` carries the two from a checkbox (or `--agent`) to these functions: `apply` sets
them on an experiment's config once, and the agents read them there (`config.switches`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import gymnasium as gym
import numpy as np


@dataclass(frozen=True)
class Switches:
    """The paper's two independent switches; both off is the standard agent."""

    time_aware: bool = False  # TA: the remaining time is part of the input (section 2)
    peb: bool = False  # PEB: bootstrap at time-limit truncations (section 3)

    @property
    def name(self) -> str:
        """ "standard", "ta", "peb" or "ta+peb": run specs, `--agent`, checkpoints."""
        parts = [p for p, on in (("ta", self.time_aware), ("peb", self.peb)) if on]
        return "+".join(parts) or "standard"

    @property
    def label(self) -> str:
        """ "Standard", "TA", "PEB" or "TA+PEB": what plots, legends and lanes say."""
        return "Standard" if self.name == "standard" else self.name.upper()

    @property
    def color(self) -> tuple[int, int, int]:
        """RGB, TA blue and PEB green as in the paper, the same in the dashboard and the report."""
        return AGENT_COLORS[self.name]

    @property
    def hex_color(self) -> str:
        return "#{:02x}{:02x}{:02x}".format(*self.color)

    @classmethod
    def parse(cls, name: str) -> Switches:
        """The inverse of `name` (any case); a ValueError names the four choices."""
        if name.lower() == "standard":
            return cls()
        parts = set(name.lower().split("+"))
        if not parts or not parts <= {"ta", "peb"}:
            raise ValueError(f"unknown agent {name!r}; use standard, ta, peb or ta+peb")
        return cls(time_aware="ta" in parts, peb="peb" in parts)

    def apply(self, config):
        """The experiment config (any dataclass with `time_aware` and `peb`) with these set."""
        return dataclasses.replace(config, time_aware=self.time_aware, peb=self.peb)


# Okabe and Ito's orange, blue, bluish green and reddish purple: told apart under
# deuteranopia and protanopia (tests/test_dashboard_projector.py checks it)
AGENT_COLORS = {
    "standard": (230, 159, 0),
    "ta": (0, 114, 178),
    "peb": (0, 158, 115),
    "ta+peb": (204, 121, 167),
}
STANDARD = Switches()
TIME_AWARE = Switches(time_aware=True)
PEB = Switches(peb=True)
TIME_AWARE_PEB = Switches(time_aware=True, peb=True)
ALL_SWITCHES = (STANDARD, TIME_AWARE, PEB, TIME_AWARE_PEB)


class SwitchedConfig:
    """Mixin of the agents' configs, whose `time_aware` and `peb` fields are the switches."""

    time_aware: bool
    peb: bool

    @property
    def switches(self) -> Switches:
        return Switches(self.time_aware, self.peb)


def remaining_time_feature(elapsed_steps, time_limit: int):
    """The remaining time normalised from +1 at reset to -1 at the limit (section 1).

    Works on ints and numpy arrays alike.
    """
    return 1.0 - 2.0 * np.asarray(elapsed_steps, dtype=np.float64) / time_limit


def remaining_steps(elapsed_steps, time_limit: int):
    """The remaining time T - t that indexes a time-aware table, v(s, T - t) (equation 3)."""
    return time_limit - np.asarray(elapsed_steps)


class RemainingTimeObservation(gym.ObservationWrapper):
    """Appends `remaining_time_feature` to a flat Box observation.

    Put it outside the `TimeLimit` it describes. `time_limit` defaults to the env's
    `max_episode_steps`; pass it explicitly to evaluate a time-aware agent under another limit.
    Unlike Gymnasium's `TimeAwareObservation` (elapsed time in [0, 1]), this is the paper's
    remaining time in [-1, 1].
    """

    def __init__(self, env: gym.Env, time_limit: int | None = None) -> None:
        super().__init__(env)
        if time_limit is None:
            time_limit = env.spec.max_episode_steps if env.spec is not None else None
        if time_limit is None or time_limit < 1:
            raise ValueError("RemainingTimeObservation needs a time limit of at least 1 step")
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"RemainingTimeObservation needs a flat Box space, got {space}")
        self.time_limit = int(time_limit)
        self.elapsed_steps = 0
        low = np.append(space.low, -1.0).astype(space.dtype)
        high = np.append(space.high, 1.0).astype(space.dtype)
        self.observation_space = gym.spaces.Box(low, high, dtype=space.dtype)

    def reset(self, *, seed=None, options=None):
        self.elapsed_steps = 0
        return super().reset(seed=seed, options=options)

    def step(self, action):
        self.elapsed_steps += 1
        return super().step(action)

    def observation(self, observation):
        feature = remaining_time_feature(self.elapsed_steps, self.time_limit)
        return np.append(observation, feature).astype(self.observation_space.dtype)


def bootstraps(terminated, truncated, peb: bool):
    """Whether a target continues from the value of the next state.

    Equation 4 (standard and TA agents): never at an episode end, timeouts included.
    Equation 6 (PEB): at every transition but an environmental termination.
    """
    terminated = np.asarray(terminated, dtype=bool)
    if peb:
        return ~terminated
    return ~(terminated | np.asarray(truncated, dtype=bool))


def td_target(reward, next_value, terminated, truncated, gamma: float, peb: bool):
    """The one-step TD target y of equations 4 and 6.

    For a time-aware agent `next_value` is v(s', T - t - 1), for the others v(s'); the rule
    for when to use it is the same function, `bootstraps`.
    """
    keep = bootstraps(terminated, truncated, peb)
    return np.asarray(reward) + gamma * np.where(keep, next_value, 0.0)


def gae_advantages(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    gamma: float,
    lam: float,
    peb: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimation over a rollout of shape (steps, envs).

    `next_values[t]` is the value of the state the transition t actually reached: for a
    truncated episode that is its final observation, not the reset observation a vector env
    returns next. The one-step error uses `bootstraps` (equations 4 and 6, section 3.1's
    change to GAE); the exponentially weighted sum never crosses an episode end.
    Returns (advantages, returns), returns being the value targets.
    """
    keep = bootstraps(terminated, truncated, peb)
    episode_goes_on = ~(np.asarray(terminated, dtype=bool) | np.asarray(truncated, dtype=bool))
    deltas = rewards + gamma * np.where(keep, next_values, 0.0) - values
    advantages = np.zeros_like(deltas, dtype=np.float64)
    running = np.zeros(deltas.shape[1:], dtype=np.float64)
    for t in range(len(deltas) - 1, -1, -1):
        running = deltas[t] + gamma * lam * episode_goes_on[t] * running
        advantages[t] = running
    return advantages, advantages + values

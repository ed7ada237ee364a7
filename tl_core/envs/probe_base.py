"""What the probe environments of `tl probe` share: a tabular model whose actions change
nothing, the elapsed steps in `info`, and observations that may hide the state.

A probe asks one question about how a learner treats the end of an episode, so nothing else
may vary: every action has the same effect (a learner's value is the same under any policy,
and V equals max Q), and the observation shows only what the question needs. Where it hides
the state (`observed_state`), states that look alike are one observation to the learner.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np

from tl_core.envs.tabular import TabularEnv, TabularModel

PROBE_ACTIONS = ("go",)  # one action: the value is the same under any policy, V = max Q


def same_for_every_action(transitions: np.ndarray, rewards: np.ndarray, n_actions: int):
    """(S, S) transition and reward tables repeated over the actions: (S, A, S) each."""
    return (
        np.repeat(transitions[:, None, :], n_actions, axis=1),
        np.repeat(rewards[:, None, :], n_actions, axis=1),
    )


class ProbeEnv(TabularEnv):
    """A `TabularEnv` whose `info` has `elapsed_steps`, the steps since the reset.

    `observed_state[s]` is what the learner sees in state s (default: s itself).
    """

    default_gamma = 0.9

    def __init__(
        self,
        model: TabularModel,
        render_mode: str | None = None,
        observed_state: Sequence[int] | None = None,
    ) -> None:
        super().__init__(model, render_mode)
        if observed_state is None:
            observed_state = range(model.n_states)
        self.observed_state = np.asarray(observed_state, dtype=np.int64)
        self.observation_space = gym.spaces.Discrete(int(self.observed_state.max()) + 1)
        self.elapsed_steps = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        state, _ = super().reset(seed=seed, options=options)
        self.elapsed_steps = 0
        return self.observed_state[state], {"elapsed_steps": 0}

    def step(self, action):
        state, reward, terminated, truncated, _ = super().step(action)
        self.elapsed_steps += 1
        info = {"elapsed_steps": self.elapsed_steps}
        return self.observed_state[state], reward, terminated, truncated, info

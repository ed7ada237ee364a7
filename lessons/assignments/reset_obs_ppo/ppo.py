"""Assignment B: find the reset-observation bug in a PPO loop (README.md beside this file).

A PPO that collects its rollouts from a Gymnasium vector env, as CleanRL's PPO does. The env
resets itself: with `AutoresetMode.SAME_STEP` the step that ends an episode already returns the
next episode's first observation. At a time-limit truncation the loop means to do
partial-episode bootstrapping (the paper's equation 6): add gamma * V(last state) to the
reward, since the task goes on past the limit. The network, GAE and the clipped update are
`examples/cleanrl_ppo.py`'s (`PPO.update`); only the collection of a rollout is here.

One thing in this file is wrong, and a probe of `tl probe` catches it. Find it and fix it;
grade your fix from the repository's root:

    python -m lessons.assignments.grade reset_obs_ppo
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from examples.cleanrl_ppo import PPO, Args, Rollout

# half the example's epochs and twice its minibatch: the probes' values settle as well, in half
# the time
ARGS = Args(update_epochs=5, num_minibatches=2)


class VectorEnvPPO(PPO):
    def __init__(self, env: gym.Env, gamma: float) -> None:
        # one env keeps the rollout one-dimensional, as `PPO.update` wants it
        self.envs = SyncVectorEnv([lambda: env], autoreset_mode=AutoresetMode.SAME_STEP)
        super().__init__(env, gamma, bootstrap_truncations=True, args=ARGS)

    def first_observation(self) -> np.ndarray:
        observations, _ = self.envs.reset()
        return observations[0]

    def reached(self, observations: np.ndarray, infos: dict) -> np.ndarray:
        """The observation each env's step reached, one row per env."""
        return observations

    def rollout(self) -> Rollout:
        batch = Rollout.empty(self.args.num_steps, self.next_obs.shape)
        for step in range(self.args.num_steps):
            action = self.act(batch, step)
            observations, rewards, terminated, truncated, infos = self.envs.step(np.array([action]))
            batch.rewards[step] = float(rewards[0])
            if truncated[0] and not terminated[0]:
                # the task goes on past a time-out: bootstrap from the state the step reached
                # (equation 6)
                batch.rewards[step] += self.bootstrap(self.reached(observations, infos)[0])
            # the sum of GAE stops at every episode end, terminated or truncated
            self.next_obs = torch.tensor(observations[0], dtype=torch.float32)
            self.next_done = torch.tensor(float(terminated[0] or truncated[0]))
        return batch


def make_agent(env: gym.Env, gamma: float) -> VectorEnvPPO:
    return VectorEnvPPO(env, gamma)

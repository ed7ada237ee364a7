"""A CleanRL-style PPO in one file, with the time-limit bug most copies of it carry, and the fix.

The bug is one line: `done = terminated or truncated`. A truncation then ends the GAE sum
without any bootstrap, as a termination does: the agent learns the time-limited return
although the observation carries no time (the paper's standard agent, section 3).

The fix keeps `done` for where an episode ends (the sum must not run into the next one),
and at a truncation, not a termination, adds gamma * V(final observation) to the reward: the
partial-episode bootstrapping of equation 6. The final observation is the one `step`
returned; the observation after `reset` belongs to the next episode.

Both factories follow `tl probe`'s protocol (`tl_core/probe/protocol.py`):

    tl probe examples.cleanrl_ppo:make_buggy     # treats truncations as terminations
    tl probe examples.cleanrl_ppo:make_fixed     # bootstraps at truncations

`PPO.update` (GAE and the clipped loss) is the one the assignment
`lessons/assignments/reset_obs_ppo/` builds on; it steps a vector env in its own `rollout`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions.categorical import Categorical


@dataclass
class Args:
    num_steps: int = 100  # steps per rollout
    learning_rate: float = 1e-3
    gae_lambda: float = 0.95
    num_minibatches: int = 4
    update_epochs: int = 10
    clip_coef: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden_size: int = 32


def layer_init(layer: nn.Linear, std: float = np.sqrt(2), bias_const: float = 0.0) -> nn.Linear:
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


class Agent(nn.Module):
    def __init__(self, obs_size: int, n_actions: int, hidden: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_size, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, 1), std=1.0),
        )
        self.actor = nn.Sequential(
            layer_init(nn.Linear(obs_size, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, n_actions), std=0.01),
        )

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def get_action_and_value(self, x: torch.Tensor, action: torch.Tensor | None = None):
        probs = Categorical(logits=self.actor(x))
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action), probs.entropy(), self.critic(x)


@dataclass
class Rollout:
    """One rollout of `num_steps` steps, each tensor indexed by step."""

    obs: torch.Tensor
    actions: torch.Tensor
    logprobs: torch.Tensor
    rewards: torch.Tensor
    dones: torch.Tensor  # 1 where the step starts a new episode
    values: torch.Tensor

    @classmethod
    def empty(cls, num_steps: int, obs_shape: torch.Size) -> Rollout:
        return cls(
            obs=torch.zeros((num_steps, *obs_shape)),
            actions=torch.zeros(num_steps, dtype=torch.long),
            logprobs=torch.zeros(num_steps),
            rewards=torch.zeros(num_steps),
            dones=torch.zeros(num_steps),
            values=torch.zeros(num_steps),
        )


class PPO:
    def __init__(
        self, env: gym.Env, gamma: float, bootstrap_truncations: bool, args: Args | None = None
    ) -> None:
        self.env = env
        self.gamma = gamma
        self.bootstrap_truncations = bootstrap_truncations
        self.args = args or Args()
        obs_size = int(np.prod(env.observation_space.shape))
        self.agent = Agent(obs_size, int(env.action_space.n), self.args.hidden_size)
        self.optimizer = torch.optim.Adam(
            self.agent.parameters(), lr=self.args.learning_rate, eps=1e-5
        )
        self.next_obs = torch.tensor(self.first_observation(), dtype=torch.float32)
        self.next_done = torch.tensor(0.0)
        self.global_step = 0

    def first_observation(self) -> Any:
        observation, _ = self.env.reset()
        return observation

    def value(self, observation) -> float:
        with torch.no_grad():
            return float(self.agent.get_value(torch.tensor(observation, dtype=torch.float32)))

    def learn(self, steps: int) -> None:
        goal = self.global_step + steps
        while self.global_step < goal:
            self.update(self.rollout())

    def act(self, batch: Rollout, step: int) -> int:
        """Record the step's observation and the policy's action, log-probability and value."""
        self.global_step += 1
        batch.obs[step] = self.next_obs
        batch.dones[step] = self.next_done
        with torch.no_grad():
            action, logprob, _, value = self.agent.get_action_and_value(self.next_obs)
        batch.values[step] = value.flatten()[0]
        batch.actions[step], batch.logprobs[step] = action, logprob
        return int(action)

    def bootstrap(self, observation) -> torch.Tensor:
        """gamma * V(observation), what a truncation adds to its reward (equation 6)."""
        with torch.no_grad():
            value = self.agent.get_value(torch.tensor(observation, dtype=torch.float32))
        return self.gamma * value.flatten()[0]

    def rollout(self) -> Rollout:
        batch = Rollout.empty(self.args.num_steps, self.next_obs.shape)
        for step in range(self.args.num_steps):
            action = self.act(batch, step)
            observation, reward, terminated, truncated, _ = self.env.step(action)
            batch.rewards[step] = float(reward)
            # the bug, alone: a timeout ends the GAE sum as a termination does, with nothing
            # after it
            done = terminated or truncated
            if self.bootstrap_truncations and truncated and not terminated:
                # the fix: the task goes on past a timeout, so bootstrap from the final
                # observation (not from the reset one that comes next)
                batch.rewards[step] += self.bootstrap(observation)
            if done:
                observation, _ = self.env.reset()
            self.next_obs = torch.tensor(observation, dtype=torch.float32)
            self.next_done = torch.tensor(float(done))
        return batch

    def update(self, batch: Rollout) -> None:
        args, agent, gamma = self.args, self.agent, self.gamma
        rewards, dones, values = batch.rewards, batch.dones, batch.values
        with torch.no_grad():
            next_value = agent.get_value(self.next_obs).flatten()[0]
            advantages = torch.zeros_like(rewards)
            lastgaelam = 0.0
            for t in reversed(range(args.num_steps)):
                if t == args.num_steps - 1:
                    nextnonterminal = 1.0 - self.next_done
                    nextvalues = next_value
                else:
                    nextnonterminal = 1.0 - dones[t + 1]
                    nextvalues = values[t + 1]
                delta = rewards[t] + gamma * nextvalues * nextnonterminal - values[t]
                lastgaelam = delta + gamma * args.gae_lambda * nextnonterminal * lastgaelam
                advantages[t] = lastgaelam
            returns = advantages + values

        minibatch_size = args.num_steps // args.num_minibatches
        indices = np.arange(args.num_steps)
        for _ in range(args.update_epochs):
            np.random.shuffle(indices)
            for start in range(0, args.num_steps, minibatch_size):
                mb = indices[start : start + minibatch_size]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(
                    batch.obs[mb], batch.actions[mb]
                )
                ratio = (newlogprob - batch.logprobs[mb]).exp()
                mb_advantages = advantages[mb]
                mb_advantages = (mb_advantages - mb_advantages.mean()) / (
                    mb_advantages.std() + 1e-8
                )
                pg_loss1 = -mb_advantages * ratio
                pg_loss2 = -mb_advantages * torch.clamp(
                    ratio, 1 - args.clip_coef, 1 + args.clip_coef
                )
                pg_loss = torch.max(pg_loss1, pg_loss2).mean()
                v_loss = 0.5 * ((newvalue.flatten() - returns[mb]) ** 2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + v_loss * args.vf_coef
                self.optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                self.optimizer.step()


def make_buggy(env: gym.Env, gamma: float) -> PPO:
    """`done = terminated or truncated`, nothing bootstrapped at a truncation."""
    return PPO(env, gamma, bootstrap_truncations=False)


def make_fixed(env: gym.Env, gamma: float) -> PPO:
    """The same, but a truncation adds gamma * V(final observation) to its reward."""
    return PPO(env, gamma, bootstrap_truncations=True)

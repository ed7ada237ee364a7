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
"""

from __future__ import annotations

from dataclasses import dataclass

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


class PPO:
    def __init__(self, env: gym.Env, gamma: float, bootstrap_truncations: bool, args=None):
        self.env = env
        self.gamma = gamma
        self.bootstrap_truncations = bootstrap_truncations
        self.args = args or Args()
        obs_size = int(np.prod(env.observation_space.shape))
        self.agent = Agent(obs_size, int(env.action_space.n), self.args.hidden_size)
        self.optimizer = torch.optim.Adam(
            self.agent.parameters(), lr=self.args.learning_rate, eps=1e-5
        )
        observation, _ = env.reset()
        self.next_obs = torch.tensor(observation, dtype=torch.float32)
        self.next_done = torch.tensor(0.0)
        self.global_step = 0

    def value(self, observation) -> float:
        with torch.no_grad():
            return float(self.agent.get_value(torch.tensor(observation, dtype=torch.float32)))

    def learn(self, steps: int) -> None:
        goal = self.global_step + steps
        while self.global_step < goal:
            self.update(*self.rollout())

    def rollout(self):
        args, env, agent = self.args, self.env, self.agent
        obs = torch.zeros((args.num_steps, *self.next_obs.shape))
        actions = torch.zeros(args.num_steps, dtype=torch.long)
        logprobs = torch.zeros(args.num_steps)
        rewards = torch.zeros(args.num_steps)
        dones = torch.zeros(args.num_steps)
        values = torch.zeros(args.num_steps)
        for step in range(args.num_steps):
            self.global_step += 1
            obs[step] = self.next_obs
            dones[step] = self.next_done
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(self.next_obs)
            values[step] = value.flatten()[0]
            actions[step], logprobs[step] = action, logprob
            observation, reward, terminated, truncated, _ = env.step(int(action))
            rewards[step] = float(reward)
            # the bug, alone: a timeout ends the GAE sum as a termination does, with nothing
            # after it
            done = terminated or truncated
            if self.bootstrap_truncations and truncated and not terminated:
                # the fix: the task goes on past a timeout, so bootstrap from the final
                # observation (not from the reset one that comes next)
                final_obs = torch.tensor(observation, dtype=torch.float32)
                with torch.no_grad():
                    rewards[step] += self.gamma * agent.get_value(final_obs).flatten()[0]
            if done:
                observation, _ = env.reset()
            self.next_obs = torch.tensor(observation, dtype=torch.float32)
            self.next_done = torch.tensor(float(done))
        return obs, actions, logprobs, rewards, dones, values

    def update(self, obs, actions, logprobs, rewards, dones, values) -> None:
        args, agent, gamma = self.args, self.agent, self.gamma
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
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(obs[mb], actions[mb])
                ratio = (newlogprob - logprobs[mb]).exp()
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

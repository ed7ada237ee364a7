"""Assignment A: add partial-episode bootstrapping to a small DQN (README.md beside this file).

A DQN in the style of CleanRL's `dqn.py`: a Q-network (a small torch MLP), a replay buffer,
a target network copied from it every few updates, and ε-greedy exploration. As written it
treats every time-limit truncation as a termination, the paper's standard agent: the TD target
stops at each `truncated` as it does at each `terminated` (equation 4 without the remaining
time in the input).

Your task is the TODO in `DQN.bootstrap_mask`. Grade it from the repository's root:

    python -m lessons.assignments.grade peb_dqn

`make_agent` follows `tl probe`'s protocol (`tl_core/probe/protocol.py`), so
`tl probe lessons.assignments.peb_dqn.dqn:make_agent --steps 500` shows the probe's full
evidence too.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


@dataclass
class Args:
    learning_rate: float = 1e-3
    buffer_size: int = 10_000
    batch_size: int = 32
    learning_starts: int = 100  # environment steps before the first update
    target_network_frequency: int = 10  # updates between copies to the target network
    epsilon: float = 0.1  # the chance of a random action
    hidden_size: int = 32


class QNetwork(nn.Module):
    def __init__(self, obs_size: int, n_actions: int, hidden: int) -> None:
        super().__init__()
        self.network = nn.Sequential(
            nn.Linear(obs_size, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, n_actions),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.network(x)


class ReplayBuffer:
    """The last `capacity` transitions, sampled uniformly. `continues` is the transition's
    bootstrap mask: 1 where its TD target goes on from the value of `next_obs`, 0 where it
    stops."""

    def __init__(self, capacity: int, obs_size: int) -> None:
        self.obs = np.zeros((capacity, obs_size), dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_size), dtype=np.float32)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.continues = np.zeros(capacity, dtype=np.float32)
        self.capacity, self.size, self.position = capacity, 0, 0

    def add(self, obs, action: int, reward: float, next_obs, continues: float) -> None:
        i = self.position
        self.obs[i], self.next_obs[i] = obs, next_obs
        self.actions[i], self.rewards[i], self.continues[i] = action, reward, continues
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> tuple[torch.Tensor, ...]:
        index = np.random.randint(0, self.size, batch_size)
        columns = (self.obs, self.actions, self.rewards, self.next_obs, self.continues)
        return tuple(torch.as_tensor(column[index]) for column in columns)


class DQN:
    def __init__(self, env: gym.Env, gamma: float, args: Args | None = None) -> None:
        self.env = env
        self.gamma = gamma
        self.args = args or Args()
        obs_size = int(np.prod(env.observation_space.shape))
        n_actions = int(env.action_space.n)
        self.q_network = QNetwork(obs_size, n_actions, self.args.hidden_size)
        self.target_network = QNetwork(obs_size, n_actions, self.args.hidden_size)
        self.target_network.load_state_dict(self.q_network.state_dict())
        self.optimizer = torch.optim.Adam(self.q_network.parameters(), lr=self.args.learning_rate)
        self.buffer = ReplayBuffer(self.args.buffer_size, obs_size)
        self.obs, _ = env.reset()
        self.global_step = 0
        self.updates = 0

    def q_values(self, observation) -> np.ndarray:
        with torch.no_grad():
            return self.q_network(torch.as_tensor(observation, dtype=torch.float32)).numpy()

    def act(self, observation) -> int:
        if random.random() < self.args.epsilon:
            return int(self.env.action_space.sample())
        return int(np.argmax(self.q_values(observation)))

    def bootstrap_mask(self, terminated: bool, truncated: bool) -> float:
        """1.0 where the TD target goes on from the value of the next state, 0.0 where it
        stops there."""
        # TODO (assignment A): partial-episode bootstrapping, the paper's equation 6.
        # A time-limit truncation is not the end of the task: the target should bootstrap
        # from the last state's value there, and stop only at an environmental termination.
        # As written it stops at both, as the standard agent does (equation 4).
        return 0.0 if terminated or truncated else 1.0

    def learn(self, steps: int) -> None:
        for _ in range(steps):
            self.global_step += 1
            action = self.act(self.obs)
            next_obs, reward, terminated, truncated, _ = self.env.step(action)
            # next_obs is the state this step reached, the final one if the episode ended:
            # the reset below happens after it is stored
            continues = self.bootstrap_mask(terminated, truncated)
            self.buffer.add(self.obs, action, float(reward), next_obs, continues)
            self.obs = next_obs
            if terminated or truncated:
                self.obs, _ = self.env.reset()
            if self.global_step > self.args.learning_starts:
                self.update()

    def update(self) -> None:
        obs, actions, rewards, next_obs, continues = self.buffer.sample(self.args.batch_size)
        with torch.no_grad():
            next_values = self.target_network(next_obs).max(dim=1).values
            # the one-step target: equation 4 or 6, as the mask stored with each transition says
            targets = rewards + self.gamma * continues * next_values
        q = self.q_network(obs).gather(1, actions[:, None]).squeeze(1)
        loss = F.mse_loss(q, targets)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        self.updates += 1
        if self.updates % self.args.target_network_frequency == 0:
            self.target_network.load_state_dict(self.q_network.state_dict())


def make_agent(env: gym.Env, gamma: float) -> DQN:
    return DQN(env, gamma)

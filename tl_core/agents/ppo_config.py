"""PPO's hyperparameters (kept apart from `ppo.py` so that reading a config needs no torch)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from tl_core.time_limits import SwitchedConfig

ENV_BACKENDS = ("auto", "envpool", "gymnasium")


@dataclass(frozen=True)
class PPOConfig(SwitchedConfig):
    env_id: str
    time_limit: int
    time_aware: bool = False
    peb: bool = False
    n_envs: int = 1
    rollout_steps: int = 2048  # per update, in total over the vector envs
    epochs: int = 10
    minibatch_size: int = 64
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    entropy_coef: float = 0.0
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden_sizes: tuple[int, ...] = (64, 64)
    normalize_observations: bool = True
    # what OpenAI Baselines' ppo2 also does (the paper's PPO): the learning rate annealed
    # linearly to 0 over the run, the value loss clipped around the rollout's values, and
    # rewards scaled by the running std of the discounted return (`VecNormalize`)
    anneal_learning_rate: bool = False
    clip_value_loss: bool = False
    normalize_rewards: bool = False
    # added to the reward of a step that ends its episode by a termination: Gym's v1 MuJoCo
    # tasks (the paper's) paid the alive bonus on the falling step too, v5 pays it only
    # while healthy, so 1.0 restores v1's Hopper and Walker2d rewards in training
    termination_bonus: float = 0.0
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    # what steps the environments (`tl_core.envs.vector`): "auto" is EnvPool where it has the
    # task, else Gymnasium; a run's stored config says which one ran
    env_backend: str = "auto"

    def __post_init__(self) -> None:
        checks = [
            (self.time_limit >= 1, f"time_limit must be at least 1, got {self.time_limit}"),
            (self.n_envs >= 1, f"n_envs must be at least 1, got {self.n_envs}"),
            (
                self.rollout_steps % self.n_envs == 0 and self.rollout_steps >= self.n_envs,
                f"rollout_steps ({self.rollout_steps}) must be a multiple of n_envs "
                f"({self.n_envs})",
            ),
            (
                1 <= self.minibatch_size <= self.rollout_steps,
                f"minibatch_size must be in [1, rollout_steps], got {self.minibatch_size}",
            ),
            (self.epochs >= 1, f"epochs must be at least 1, got {self.epochs}"),
            (self.epochs <= 1000, f"epochs must be at most 1000, got {self.epochs}"),
            (self.n_envs <= 1024, f"n_envs must be at most 1024, got {self.n_envs}"),
            (
                self.rollout_steps <= 10_000_000,
                f"rollout_steps must be at most 10,000,000, got {self.rollout_steps}",
            ),
            (
                self.time_limit <= 1_000_000_000,
                f"time_limit must be at most 1,000,000,000, got {self.time_limit}",
            ),
            (
                len(self.hidden_sizes) <= 8 and max(self.hidden_sizes, default=1) <= 4096,
                f"hidden_sizes: at most 8 layers of 4096 units, got {self.hidden_sizes}",
            ),
            (
                0 < self.learning_rate < 1,
                f"learning_rate must be in (0, 1), got {self.learning_rate}",
            ),
            (0 <= self.gamma <= 1, f"gamma must be in [0, 1], got {self.gamma}"),
            (0 <= self.gae_lambda <= 1, f"gae_lambda must be in [0, 1], got {self.gae_lambda}"),
            (0 < self.clip_range < 1, f"clip_range must be in (0, 1), got {self.clip_range}"),
            (self.entropy_coef >= 0, f"entropy_coef must be >= 0, got {self.entropy_coef}"),
            (self.value_coef > 0, f"value_coef must be > 0, got {self.value_coef}"),
            (self.max_grad_norm > 0, f"max_grad_norm must be > 0, got {self.max_grad_norm}"),
            (
                math.isfinite(self.termination_bonus) and abs(self.termination_bonus) <= 1e6,
                f"termination_bonus must be a finite number within ±1e6, got "
                f"{self.termination_bonus}",
            ),
            (
                len(self.hidden_sizes) >= 1 and min(self.hidden_sizes) >= 1,
                f"hidden_sizes must be positive, got {self.hidden_sizes}",
            ),
        ]
        checks.append(
            (
                self.env_backend in ENV_BACKENDS,
                f"env_backend must be one of {', '.join(ENV_BACKENDS)}, got {self.env_backend!r}",
            )
        )
        for ok, message in checks:
            if not ok:
                raise ValueError(message)


# A PPO learning-curve point: training steps, the evaluation's return (or the preset's
# metric), discounted return and length, the recent training episodes' return, wall seconds.
CURVE_KEYS = ("step", "return", "discounted_return", "length", "training_return", "seconds")

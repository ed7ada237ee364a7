"""`tl probe sb3:ALGORITHM`: Stable-Baselines3's PPO, A2C, DQN and SAC as probe targets.

Each is a factory of the user protocol (`tl_core.probe.protocol`), so SB3 runs the same path
as a learner of your own. `--set` passes keyword arguments to the algorithm, nested ones by
dotted keys (`replay_buffer_kwargs.handle_timeout_termination=false`); they go over the
probe's own settings below, which the evidence reports.

What SB3 2.x does at a truncation: PPO and A2C always add gamma V(final observation) to the
reward of a truncated step; DQN and SAC bootstrap there only with the replay buffer's
`handle_timeout_termination=True` (its default). Its `DummyVecEnv` reports a truncation only
where the episode did not also terminate.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np

from tl_core.probe.probes import GAMMA, ProbeRun
from tl_core.probe.settings import ProbeError, merged

INSTALL = "pip install 'stable-baselines3>=2.3' (or the bench extra: pip install -e '.[bench]')"
SMALL_NETWORK = {"net_arch": [32, 32]}
# Why each departs from SB3's defaults: a probe has a few thousand steps, not a million.
PROBE_SETTINGS: dict[str, dict[str, Any]] = {
    # rollouts of 200 steps, a multiple of both limits of the constant probe
    "PPO": {
        "n_steps": 200,
        "batch_size": 50,
        "learning_rate": 3e-3,
        "policy_kwargs": SMALL_NETWORK,
    },
    "A2C": {"n_steps": 25, "learning_rate": 1e-3, "policy_kwargs": SMALL_NETWORK},
    # SB3's target_update_interval (10,000) and learning_starts (100) are for long runs; a
    # probe's actions change nothing, so exploration does not matter
    "DQN": {
        "learning_rate": 1e-3,
        "learning_starts": 100,
        "target_update_interval": 50,
        "train_freq": 1,
        "buffer_size": 20_000,
        "policy_kwargs": SMALL_NETWORK,
    },
    # no entropy term, which would shift the values; one action dimension, binned onto the
    # probe's two actions
    "SAC": {
        "ent_coef": 0.0,
        "learning_rate": 1e-3,
        "learning_starts": 200,
        "buffer_size": 20_000,
        "policy_kwargs": SMALL_NETWORK,
    },
}
DEFAULT_STEPS = {"PPO": 5_000, "A2C": 5_000, "DQN": 3_000, "SAC": 6_000}


class BoxActions(gym.ActionWrapper):
    """A Discrete env driven by one action in [-1, 1], cut into equal bins (for SAC)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.n = int(env.action_space.n)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def action(self, action):
        position = (float(np.asarray(action).reshape(-1)[0]) + 1.0) / 2.0
        return min(int(position * self.n), self.n - 1)


class SB3Learner:
    """An SB3 model under the probe protocol: `learn` goes on, `value` reads its critic."""

    def __init__(self, model, algorithm: str) -> None:
        from stable_baselines3.common.logger import Logger

        # a logger that writes nowhere: SB3's default makes a folder in /tmp for every model
        model.set_logger(Logger(folder=None, output_formats=[]))
        self.model = model
        self.algorithm = algorithm

    def learn(self, steps: int) -> None:
        self.model.learn(steps, reset_num_timesteps=False)

    def value(self, observation: np.ndarray) -> float:
        import torch

        policy = self.model.policy
        obs = policy.obs_to_tensor(np.asarray(observation, dtype=np.float32))[0]
        with torch.no_grad():
            if self.algorithm in ("PPO", "A2C"):
                return float(policy.predict_values(obs)[0, 0])
            if self.algorithm == "DQN":
                return float(self.model.q_net(obs).max())
            action = self.model.actor(obs, deterministic=True)
            return float(self.model.critic.q1_forward(obs, action)[0, 0])


def sb3_target(name: str, settings: dict[str, Any]):
    from tl_core.probe.protocol import SeparateLearners
    from tl_core.probe.targets import Target

    algorithm = name.removeprefix("sb3:")
    if algorithm not in PROBE_SETTINGS:
        raise ProbeError(
            f"unknown target {name!r}; SB3 targets: sb3:{', sb3:'.join(PROBE_SETTINGS)}"
        )
    try:
        import stable_baselines3
    except ImportError:
        raise ProbeError(f"{name} needs Stable-Baselines3: {INSTALL}") from None
    kwargs = merged({"gamma": GAMMA, **PROBE_SETTINGS[algorithm]}, settings)
    for fixed in ("env", "policy", "verbose", "device"):
        if fixed in kwargs:
            raise ProbeError(f"{name}: {fixed} is set by the probe, not by --set")
    algorithm_class = getattr(stable_baselines3, algorithm)

    def make(env: gym.Env, gamma: float) -> SB3Learner:
        if algorithm == "SAC":
            env = BoxActions(env)
        try:
            # a copy: SB3 writes into the dictionaries it gets (A2C adds its optimizer class)
            options = copy.deepcopy(kwargs)
            model = algorithm_class("MlpPolicy", env, verbose=0, device="cpu", **options)
        except (TypeError, ValueError, AssertionError) as error:
            raise ProbeError(f"{name}: {error}") from None
        return SB3Learner(model, algorithm)

    shown = {"algorithm": algorithm, "stable_baselines3": stable_baselines3.__version__, **kwargs}

    def start(run: ProbeRun, seeds):
        return SeparateLearners(make, name, run, seeds, kwargs["gamma"])

    return Target(
        name, shown, DEFAULT_STEPS[algorithm], start, lam=target_lambda(algorithm, kwargs)
    )


def target_lambda(algorithm: str, kwargs: dict[str, Any]) -> float | None:
    """The lambda of the algorithm's value targets (SB3's defaults: PPO 0.95, A2C 1.0; DQN
    and SAC one-step, unless n-step replay is asked for)."""
    if algorithm in ("PPO", "A2C"):
        return float(kwargs.get("gae_lambda", 0.95 if algorithm == "PPO" else 1.0))
    n_steps = kwargs.get("n_steps", 1)
    buffer_steps = (kwargs.get("replay_buffer_kwargs") or {}).get("n_steps", 1)
    return 0.0 if n_steps == 1 and buffer_steps == 1 else None

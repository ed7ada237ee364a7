"""What `tl probe` can train: a target's name resolved to something that learns a probe run
for every seed and reports its values.

- `tl:standard`, `tl:ta`, `tl:peb`, `tl:ta+peb`: the project's PPO, on a small configuration
  (`PPO_PROBE_SETTINGS`);
- `tl:q-standard`, `tl:q-ta`, `tl:q-peb`, `tl:q-ta+peb`: its tabular Q-learning
  (`Q_PROBE_SETTINGS`), which samples each probe's exact model;
- `sb3:PPO`, `sb3:A2C`, `sb3:DQN`, `sb3:SAC`: Stable-Baselines3 (`tl_core.probe.sb3`);
- `module:function`: a learner of your own (`tl_core.probe.protocol`).

`--set` changes a target's settings: our agents' config fields, SB3's keyword arguments.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from tl_core.probe.probes import GAMMA, ProbeRun
from tl_core.probe.settings import ProbeError, merged
from tl_core.time_limits import Switches, remaining_time_feature


class Trainee(Protocol):
    """A target learning one probe run for every seed at once."""

    seeds: tuple[int, ...]

    def learn(self, steps: int) -> None: ...  # `steps` more environment steps per seed

    def values(self, observation: np.ndarray, info: dict) -> np.ndarray: ...  # one per seed

    def close(self) -> None: ...


@dataclass
class Target:
    name: str
    settings: dict[str, Any]  # what it learns with, as the evidence reports it
    default_steps: int
    start: Callable[[ProbeRun, Sequence[int]], Trainee]
    skips: Callable[[ProbeRun], str | None] = field(default=lambda run: None)
    lam: float | None = None  # the lambda of its value targets, where known (0: TD(0))


# -- our PPO ---------------------------------------------------------------------------------

# Small enough to learn a probe in seconds; 50 steps per env and update, a multiple of both
# limits of the constant probe, so rollouts and episodes end together.
PPO_PROBE_SETTINGS: dict[str, Any] = {
    "n_envs": 4,
    "rollout_steps": 200,
    "epochs": 10,
    "minibatch_size": 50,
    "learning_rate": 1e-3,
    "hidden_sizes": (32, 32),
}
# A small constant step size over many episodes side by side: the calibration probe's random
# terminations make its targets noisy, and a decaying step size would settle too slowly to
# tell apart from convergence. 25 episodes, a multiple of both limits of the constant probe:
# staggered (`TabularTrainee`), as many of them meet the limit at every step.
Q_PROBE_SETTINGS: dict[str, Any] = {
    "behaviour": "random",
    "step_size": 0.03,
    "n_envs": 25,
}
FIXED_KEYS = ("env_id", "env_kwargs", "env_backend", "time_limit", "time_aware", "peb")


def config_with(config_type: type, base: dict[str, Any], settings: dict[str, Any], name: str):
    """`config_type(**base, **settings)`, every setting checked against its fields."""
    fields = {f.name: f for f in dataclasses.fields(config_type)}
    for key, value in settings.items():
        if key in FIXED_KEYS:
            raise ProbeError(f"{name}: {key} is set by the probe, not by --set")
        if key not in fields:
            known = ", ".join(sorted(k for k in fields if k not in FIXED_KEYS))
            raise ProbeError(f"{name}: unknown setting {key!r}; settings: {known}")
        if isinstance(value, dict):
            raise ProbeError(f"{name}: {key} takes a value, not nested settings")
    values = merged(base, settings)
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        return config_type(**values)
    except (TypeError, ValueError) as error:
        raise ProbeError(f"{name}: {error}") from None


class PPOTrainee:
    def __init__(self, config, run: ProbeRun, seeds: Sequence[int]) -> None:
        from tl_core.agents.ppo import PPO

        self.seeds = tuple(seeds)
        self.config = dataclasses.replace(
            config, env_id=run.env_id, time_limit=run.time_limit, env_backend="gymnasium"
        )
        self.agent = PPO(self.config, self.seeds)
        self._actor = None

    def learn(self, steps: int) -> None:
        goal = self.agent.steps + steps
        while self.agent.steps < goal:
            self.agent.train_iteration()
        self._actor = None

    def values(self, observation: np.ndarray, info: dict) -> np.ndarray:
        if self._actor is None:
            self._actor = self.agent.actor()
        raw = np.asarray(observation, dtype=np.float64)
        if self.config.time_aware:
            feature = remaining_time_feature(info["elapsed_steps"], self.config.time_limit)
            raw = np.append(raw, feature)
        members = range(len(self.seeds))
        return np.array([self._actor.member(m).value_of(raw[None])[0] for m in members])

    def close(self) -> None:
        self.agent.envs.close()


def ppo_target(name: str, switches: Switches, settings: dict[str, Any]) -> Target:
    from tl_core.agents.ppo_config import PPOConfig

    base = {"env_id": "", "time_limit": 1, "gamma": GAMMA, **PPO_PROBE_SETTINGS}
    config = switches.apply(config_with(PPOConfig, base, settings, name))
    shown = {k: v for k, v in dataclasses.asdict(config).items() if k not in FIXED_KEYS}
    shown["hidden_sizes"] = list(config.hidden_sizes)
    shown.update(time_aware=switches.time_aware, peb=switches.peb)
    return Target(name, shown, 10_000, functools.partial(PPOTrainee, config), lam=config.gae_lambda)


# -- our tabular Q-learning --------------------------------------------------------------------


class TabularTrainee:
    def __init__(self, config, run: ProbeRun, seeds: Sequence[int]) -> None:
        from tl_core.agents.qlearning import VectorQLearning

        self.seeds = tuple(seeds)
        config = dataclasses.replace(config, time_limit=run.time_limit)
        self.learner = VectorQLearning(run.model(), config, self.seeds)
        # Episodes side by side start at staggered steps: in step with each other, all of
        # them would meet the limit on the same update and pull the value by the same much.
        self.learner.elapsed[:] = np.arange(config.n_envs) * run.time_limit // config.n_envs

    def learn(self, steps: int) -> None:
        self.learner.run(math.ceil(steps / self.learner.config.n_envs))

    def values(self, observation: np.ndarray, info: dict) -> np.ndarray:
        state = int(np.argmax(observation))
        time = int(self.learner.time_index(np.asarray(info["elapsed_steps"])))
        return self.learner.q[:, time, state].max(-1)

    def close(self) -> None:
        pass


def tabular_skips(run: ProbeRun) -> str | None:
    if run.probe == "terminal-at-limit":
        return (
            "a tabular learner sees the model's states, and this probe's states differ only by "
            "a hidden step count; its learner never bootstraps at a termination by "
            "construction (tl_core.time_limits.bootstraps)"
        )
    return None


def tabular_target(name: str, switches: Switches, settings: dict[str, Any]) -> Target:
    from tl_core.agents.qlearning import QLearningConfig

    base = {"time_limit": 1, "gamma": GAMMA, **Q_PROBE_SETTINGS}
    config = switches.apply(config_with(QLearningConfig, base, settings, name))
    shown = {k: v for k, v in dataclasses.asdict(config).items() if k not in FIXED_KEYS}
    shown.update(time_aware=switches.time_aware, peb=switches.peb)
    return Target(
        name,
        shown,
        40_000,
        functools.partial(TabularTrainee, config),
        tabular_skips,
        lam=0.0,
    )


# -- every target ------------------------------------------------------------------------------

OUR_AGENTS = ("standard", "ta", "peb", "ta+peb")
OUR_TARGETS = (*(f"tl:{a}" for a in OUR_AGENTS), *(f"tl:q-{a}" for a in OUR_AGENTS))


def resolve_target(name: str, settings: dict[str, Any]) -> Target:
    """The target `name` with `settings` (from `--set`) applied; a ProbeError if either is
    wrong."""
    if name in OUR_TARGETS:
        agent = name.removeprefix("tl:")
        if agent.startswith("q-"):
            return tabular_target(name, Switches.parse(agent[2:]), settings)
        return ppo_target(name, Switches.parse(agent), settings)
    if name.startswith("tl:"):
        raise ProbeError(f"unknown target {name!r}; ours: {', '.join(OUR_TARGETS)}")
    if name.startswith("sb3:"):
        from tl_core.probe.sb3 import sb3_target

        return sb3_target(name, settings)
    if ":" in name:
        return module_target(name, settings)
    raise ProbeError(
        f"unknown target {name!r}: give tl:AGENT ({', '.join(OUR_TARGETS)}), sb3:ALGORITHM "
        "(PPO, A2C, DQN, SAC) or module:function"
    )


def module_target(spec: str, settings: dict[str, Any]) -> Target:
    from tl_core.probe.protocol import SeparateLearners, load_factory

    if settings:
        raise ProbeError(f"{spec}: --set is for tl: and sb3: targets; configure your own in code")
    factory = load_factory(spec)
    return Target(
        spec,
        {},
        20_000,
        lambda run, seeds: SeparateLearners(factory, spec, run, seeds, GAMMA),
    )

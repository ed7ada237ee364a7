"""The protocol through which `tl probe module:function` trains a learner of your own.

    def make_agent(env: gymnasium.Env, gamma: float) -> Learner

`env` is a probe environment, already under Gymnasium's `TimeLimit` (a truncation is
`truncated=True`; the steps since the reset are in `info["elapsed_steps"]`), with flat float
observations (a Box) and Discrete actions. `gamma` is the discount to learn with. Put
anything your training adds around an environment inside the factory: a time-aware
wrapper, a vector env, reward scaling. The factory returns a learner with

    learn(steps: int) -> None       train for `steps` more environment steps (it is called
                                    more than once: each call goes on where the last ended)

and one of

    value(observation) -> float     its value estimate V of an observation
    q_values(observation) -> array  its Q of each action (the probe reads the largest)

`value` and `q_values` may take the step's `info` as a second argument; a time-aware learner
finds its remaining time there: `info["elapsed_steps"]` and the limit `env.spec.max_episode_steps`.

Before the factory and each `learn` call for a seed, the probe seeds Python's, NumPy's and
(if installed) torch's global generators, and it resets the env with the seed once
(`env.reset(seed=seed)`, `env.action_space.seed(seed)`), so a probe is fully determined by
the target, its settings and the seeds. `tl probe` imports the module with the current
directory on `sys.path`: run it from the folder that holds your module (or its package).
`examples/cleanrl_ppo.py` follows this protocol.
"""

from __future__ import annotations

import importlib
import inspect
import random
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from tl_core.envs.factory import make_env
from tl_core.probe.probes import ProbeRun
from tl_core.probe.settings import ProbeError

Factory = Callable[[Any, float], Any]
ValueReader = Callable[[np.ndarray, dict], float]


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    try:
        import torch
    except ImportError:
        return
    torch.manual_seed(seed)


def load_factory(spec: str) -> Factory:
    """The function `module:function` names (`package.module:function` too)."""
    module_name, _, function_name = spec.partition(":")
    if not module_name or not function_name:
        raise ProbeError(f"a target of your own is module:function, got {spec!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ProbeError(f"cannot import {module_name!r} for target {spec!r}: {error}") from None
    factory = getattr(module, function_name, None)
    if not callable(factory):
        raise ProbeError(f"{module_name} has no function {function_name!r}")
    return factory


def takes_info(method: Callable) -> bool:
    """Whether `method(observation, info)` is how to call it (two positional parameters)."""
    try:
        parameters = inspect.signature(method).parameters.values()
    except (TypeError, ValueError):
        return False
    positional = [
        p
        for p in parameters
        if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.VAR_POSITIONAL)
    ]
    return len(positional) >= 2 or any(p.kind == p.VAR_POSITIONAL for p in positional)


def value_reader(learner: Any, spec: str) -> ValueReader:
    """V of an observation by the learner's `value`, or its largest `q_values`."""
    if not callable(getattr(learner, "learn", None)):
        raise ProbeError(f"{spec} returned {type(learner).__name__}, which has no learn(steps)")
    for name in ("value", "q_values"):
        method = getattr(learner, name, None)
        if callable(method):
            break
    else:
        raise ProbeError(f"{spec} returned a learner with neither value(obs) nor q_values(obs)")
    with_info = takes_info(method)
    reduce = float if name == "value" else (lambda q: float(np.max(np.asarray(q))))

    def read(observation: np.ndarray, info: dict) -> float:
        return reduce(method(observation, info) if with_info else method(observation))

    return read


class SeparateLearners:
    """One learner per seed, each made by the factory on its own env; together they answer
    as one trainee (`learn` for all, `values` one per seed)."""

    def __init__(
        self, factory: Factory, spec: str, run: ProbeRun, seeds: Sequence[int], gamma: float
    ) -> None:
        self.seeds = tuple(seeds)
        self.learners, self.readers, self.envs = [], [], []
        self._calls = 0
        for seed in self.seeds:
            seed_everything(seed)
            env = make_env(run.env_id, run.time_limit, time_aware=False)
            env.reset(seed=seed)
            env.action_space.seed(seed)
            learner = factory(env, gamma)
            self.readers.append(value_reader(learner, spec))
            self.learners.append(learner)
            self.envs.append(env)

    def learn(self, steps: int) -> None:
        self._calls += 1
        for seed, learner in zip(self.seeds, self.learners, strict=True):
            seed_everything(seed + self._calls)
            learner.learn(int(steps))

    def values(self, observation: np.ndarray, info: dict) -> np.ndarray:
        return np.array([read(observation, dict(info)) for read in self.readers])

    def close(self) -> None:
        for env in self.envs:
            env.close()

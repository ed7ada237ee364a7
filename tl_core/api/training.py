"""Train tabular Q-learning agents (the paper's tabular experiments), several seeds at once.

`train("two-goal-gridworld", "peb", seeds=range(3))` runs the preset with the agent's
switches (`tl_core.train_tabular`, the code behind `tl train`) and returns each seed's final
table and learning curve. Any field of the preset's config can be overridden by keyword
(`steps=500`, `gamma=0.5`, `time_limit=5`, `replay_capacity=1000`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tl_core.analysis.seeds import SeedAggregate, aggregate_curves
from tl_core.presets import PRESETS, TabularExperiment, get_preset
from tl_core.time_limits import Switches
from tl_core.train_tabular import combine_tabular, train_tabular_seeds

Curve = SeedAggregate  # steps, mean, stderr (over seeds) and count (seeds behind each point)


def tabular_presets() -> list[str]:
    """The names of the tabular presets, the paper's tabular experiments."""
    return [name for name, preset in PRESETS.items() if preset.kind == "tabular"]


def tabular_config(
    preset: str, agent: str | Switches = "standard", **overrides: Any
) -> TabularExperiment:
    """The preset's config with the agent's switches ("standard", "ta", "peb", "ta+peb") and
    the overrides applied; a bad value raises a ValueError that says why."""
    config = get_preset(preset).config
    if not isinstance(config, TabularExperiment):
        raise ValueError(f"{preset!r} is a PPO preset; tabular presets: {tabular_presets()}")
    switches = agent if isinstance(agent, Switches) else Switches.parse(agent)
    return switches.apply(dataclasses.replace(config, **overrides))


@dataclass(frozen=True)
class TabularRun:
    """The seeds of one trained agent."""

    config: TabularExperiment
    seeds: tuple[int, ...]
    tables: np.ndarray  # [seed, tau, s, a] for a time-aware agent, [seed, s, a] otherwise
    returns: np.ndarray  # per seed: the greedy policy's mean evaluation return
    curve: Curve  # the greedy policy's evaluation return over training
    summary: dict[str, Any]  # what `tl train` prints: seed averages, `values`, `policy`, ...

    @property
    def agent(self) -> Switches:
        return self.config.switches

    @property
    def mean_table(self) -> np.ndarray:
        """The table averaged over seeds."""
        return self.tables.mean(0)

    @property
    def greedy_values(self) -> np.ndarray:
        """max_a Q of each seed's table, averaged over seeds."""
        return self.tables.max(-1).mean(0)


def train_config(config: TabularExperiment, seeds: Iterable[int] = (0,)) -> TabularRun:
    """Train every seed of `config` at once."""
    runs = train_tabular_seeds(config, [int(seed) for seed in seeds])
    return TabularRun(
        config=config,
        seeds=tuple(run["seed"] for run in runs),
        tables=np.stack([run["q"] for run in runs]),
        returns=np.array([run["metrics"]["return"] for run in runs]),
        curve=aggregate_curves([run["curve"] for run in runs], "return"),
        summary=combine_tabular(config, runs),
    )


def train(
    preset: str,
    agent: str | Switches = "standard",
    seeds: Iterable[int] = (0,),
    **overrides: Any,
) -> TabularRun:
    """Train a tabular preset's agent for the given seeds (`tabular_config` for the rest)."""
    return train_config(tabular_config(preset, agent, **overrides), seeds)

"""What a run is: a preset, an agent (the TA and PEB switches), a resolved config and a seed.

A run's key is a stable hash of its kind, its fully resolved config (every value used, the
switches included), its seed and the algorithm's version below, so that two requests for the
same run find each other in the store however they were spelled on the command line.

Change `ALGORITHM_VERSIONS` whenever a change of code changes the numbers a run produces
(the learning rule, the sampling pattern of the random numbers, an environment's dynamics, the
evaluation protocol): stored runs of the old version then stop being reused, and stay listed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from typing import Any

# ppo-2: seed groups (batched acting and updates, autograd and torch's Adam), EnvPool stepping
ALGORITHM_VERSIONS = {"tabular": "qlearning-1", "ppo": "ppo-2"}
# Options added after runs were stored, and the value that does what the code did before
# them: at that value they stay out of the key, so every stored run keeps its key.
KEY_NEUTRAL_DEFAULTS: dict[str, Any] = {
    "algorithm": "qlearning",
    "anneal_learning_rate": False,
    "clip_value_loss": False,
    "normalize_rewards": False,
    "termination_bonus": 0.0,
}


def key_config(config: dict[str, Any]) -> dict[str, Any]:
    """The config as the run key sees it: without the options at their neutral default."""
    return {
        name: value
        for name, value in config.items()
        if not (name in KEY_NEUTRAL_DEFAULTS and value == KEY_NEUTRAL_DEFAULTS[name])
    }


@dataclass(frozen=True)
class RunSpec:
    preset: str
    kind: str  # "tabular" or "ppo"
    agent: str  # "standard", "ta", "peb" or "ta+peb"
    seed: int
    config: dict[str, Any]  # fully resolved, with time_aware and peb

    @property
    def version(self) -> str:
        return ALGORITHM_VERSIONS[self.kind]

    @property
    def key(self) -> str:
        identity = {
            "kind": self.kind,
            "version": self.version,
            "config": key_config(self.config),
            "seed": self.seed,
        }
        text = json.dumps(identity, sort_keys=True, separators=(",", ":"), default=list)
        return hashlib.sha256(text.encode()).hexdigest()[:24]


def specs_for(preset_name: str, kind: str, config, switches, seeds) -> list[RunSpec]:
    """One spec per seed, for an experiment dataclass and its `Switches` (set here, once).
    A PPO config's `env_backend` "auto" becomes the backend that will step it here (the
    numbers differ)."""
    config = switches.apply(config)
    if kind == "ppo" and config.env_backend == "auto":
        from tl_core.envs.vector import resolve_backend

        backend = resolve_backend("auto", config.env_id, config.env_kwargs)
        config = dataclasses.replace(config, env_backend=backend)
    resolved = dataclasses.asdict(config)
    normalised = json.loads(json.dumps(resolved, default=list))  # tuples as lists, as stored
    return [RunSpec(preset_name, kind, switches.name, int(seed), normalised) for seed in seeds]

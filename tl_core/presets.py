"""The paper's experiments as typed, named configurations.

A preset is a complete configuration: `resolve` applies `--set key=value` overrides with the
types of the dataclass fields (or of the environment's constructor, for environment options),
so every run is fully described by its resolved config and its seed.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import UnionType
from typing import Any, Union, get_args, get_origin, get_type_hints

import gymnasium as gym

from tl_core.agents.ppo_config import PPOConfig
from tl_core.agents.qlearning import QLearningConfig

PAPER_SEEDS = tuple(range(0, 10_000, 1000))  # 0, 1000, ..., 9000 (section 1)


class PresetError(ValueError):
    """A preset name or an override that cannot be used; the message says why."""


TABULAR_ALGORITHMS = ("qlearning", "reinforce")


@dataclass(frozen=True, kw_only=True)
class TabularExperiment(QLearningConfig):
    """A tabular learner on one of the tabular environments (sections 2.1-2.3, 3.1, 3.4):
    Q-learning (`tl_core.agents.qlearning`) or REINFORCE (`tl_core.agents.reinforce`, where
    a step is one update from `n_envs` whole episodes and `step_size` its learning rate)."""

    env_id: str
    steps: int
    eval_every: int = 0  # 0: about 20 points on the learning curve
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    algorithm: str = "qlearning"  # one of TABULAR_ALGORITHMS

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.algorithm not in TABULAR_ALGORITHMS:
            raise ValueError(
                f"algorithm must be one of {', '.join(TABULAR_ALGORITHMS)}, not {self.algorithm!r}"
            )
        if self.algorithm == "reinforce" and (self.peb or self.replay_capacity):
            # a PresetError: `--agent peb` is a choice of the user's, not a broken config
            raise PresetError(
                "REINFORCE learns from whole episodes' returns: it has no value to bootstrap "
                "from (no PEB) and no replay buffer; use --agent standard or ta"
            )
        if not 1 <= self.steps <= 1_000_000_000:
            raise ValueError(f"steps must be in 1..1,000,000,000, got {self.steps}")
        if self.eval_every < 0:
            raise ValueError(f"eval_every must be >= 0, got {self.eval_every}")


METRICS = ("return", "discounted_return", "targets")


@dataclass(frozen=True, kw_only=True)
class PPOExperiment(PPOConfig):
    """PPO on a Gymnasium task (sections 2.3-2.4, 3.2-3.3)."""

    steps: int = 1_000_000
    eval_every: int = 20_480  # training steps between points of the learning curve
    eval_time_limit: int | None = None  # the final evaluation's limit; None: the training one
    eval_episodes: int = 10
    curve_eval_time_limit: int | None = None  # None: eval_time_limit
    curve_eval_episodes: int = 5
    metric: str = "return"  # the headline of this experiment, one of METRICS

    def __post_init__(self) -> None:
        super().__post_init__()
        checks = [
            (
                1 <= self.steps <= 10_000_000_000,
                f"steps must be in 1..10,000,000,000, got {self.steps}",
            ),
            (
                self.eval_episodes <= 10_000 and self.curve_eval_episodes <= 10_000,
                "evaluation episodes must be at most 10,000",
            ),
            (self.eval_every >= 1, f"eval_every must be at least 1, got {self.eval_every}"),
            (
                self.eval_episodes >= 1,
                f"eval_episodes must be at least 1, got {self.eval_episodes}",
            ),
            (
                self.curve_eval_episodes >= 1,
                f"curve_eval_episodes must be at least 1, got {self.curve_eval_episodes}",
            ),
            (
                self.eval_time_limit is None or self.eval_time_limit >= 1,
                f"eval_time_limit must be at least 1, got {self.eval_time_limit}",
            ),
            (
                self.curve_eval_time_limit is None or self.curve_eval_time_limit >= 1,
                f"curve_eval_time_limit must be at least 1, got {self.curve_eval_time_limit}",
            ),
            (self.metric in METRICS, f"metric must be one of {', '.join(METRICS)}"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(message)

    @property
    def final_eval_limit(self) -> int:
        return self.eval_time_limit or self.time_limit

    @property
    def curve_eval_limit(self) -> int:
        return self.curve_eval_time_limit or self.final_eval_limit


Experiment = TabularExperiment | PPOExperiment


@dataclass(frozen=True)
class Preset:
    name: str
    description: str
    config: Experiment
    seeds: tuple[int, ...] = PAPER_SEEDS
    # Values of one config field that the preset trains one after another (Fig. 7's buffers);
    # overriding that field with --set trains only the given value.
    sweep: tuple[str, tuple[Any, ...]] | None = None

    @property
    def kind(self) -> str:
        return "tabular" if isinstance(self.config, TabularExperiment) else "ppo"


PRESETS: dict[str, Preset] = {}
# Random actions with a step size of n ** -0.9 for the n-th update of an entry: it converges
# to the exact fixed points within the tests' 1% in 2000 steps of 256 episodes per seed.
DECAYING = {"step_size": 1.0, "step_size_decay": 0.9}


def register(preset: Preset) -> Preset:
    PRESETS[preset.name] = preset
    return preset


register(
    Preset(
        "last-moment",
        "The Last Moment problem (2.1): stay for T-1 steps, then jump. Random actions, gamma=1.",
        TabularExperiment(
            env_id="tl/LastMoment-v0", time_limit=3, gamma=1.0, steps=400, **DECAYING, n_envs=64
        ),
    )
)
register(
    Preset(
        "two-goal-gridworld",
        "The Two-Goal Gridworld (Fig. 1): T=3, gamma=0.99, random actions, decaying step size.",
        TabularExperiment(
            env_id="tl/TwoGoalGridworld-v0",
            time_limit=3,
            gamma=0.99,
            steps=2000,
            **DECAYING,
            n_envs=256,
        ),
    )
)
# REINFORCE: batches of 64 episodes, learning rate 1 / sqrt(update). Its time-unaware
# policy reaches the best stochastic one (P(jump) = 0.5 at T=2, within 0.01 for the ten
# paper seeds) in 400 updates, well under a second.
REINFORCE = {"algorithm": "reinforce", "step_size": 1.0, "step_size_decay": 0.5, "n_envs": 64}
register(
    Preset(
        "last-moment-reinforce",
        "The Last Moment problem (2.1) with tabular REINFORCE: softmax policy, gamma=1; "
        "time-unaware it can only randomise (P(jump) = 0.5 at T=2, never for T>2).",
        TabularExperiment(
            env_id="tl/LastMoment-v0", time_limit=3, gamma=1.0, steps=400, **REINFORCE
        ),
    )
)
register(
    Preset(
        "two-goal-gridworld-reinforce",
        "The Two-Goal Gridworld (Fig. 1) with tabular REINFORCE: T=3, gamma=0.99; the "
        "time-unaware policy approaches the best stochastic stationary one.",
        TabularExperiment(
            env_id="tl/TwoGoalGridworld-v0",
            time_limit=3,
            gamma=0.99,
            steps=600,
            **{**REINFORCE, "step_size_decay": 0.0},  # a constant rate: its optimum is nearly
            # deterministic, approached as the preferences grow
        ),
    )
)
register(
    Preset(
        "queue-of-cars-tabular",
        "Queue of Cars (2.3) with tabular Q-learning: T=15, gamma=0.99, random actions.",
        TabularExperiment(
            env_id="tl/QueueOfCars-v0",
            time_limit=15,
            gamma=0.99,
            steps=2000,
            **DECAYING,
            n_envs=256,
        ),
    )
)
register(
    Preset(
        "difficult-gridworld-replay",
        "Experience replay on the Difficult Gridworld (Fig. 7): Q initialised to 0, gamma=1, "
        "T=200, epsilon=0.1, one run per buffer size, 30 seeds 0..29.",
        TabularExperiment(
            env_id="tl/DifficultGridworld-v0",
            time_limit=200,
            gamma=1.0,
            steps=30_000,
            behaviour="epsilon-greedy",
            epsilon=0.1,
            step_size=0.5,
            step_size_decay=0.0,
            replay_capacity=100,
            replay_batch=10,
            eval_every=500,
        ),
        seeds=tuple(range(30)),
        sweep=("replay_capacity", (100, 1_000, 10_000, 100_000)),
    )
)


# -- PPO: the paper's MuJoCo comparison (Fig. 3) and special experiments --------------------

MUJOCO_TASKS = {  # preset name -> (Gymnasium id, time limit)
    "hopper": ("Hopper-v5", 1000),
    "walker2d": ("Walker2d-v5", 1000),
    "halfcheetah": ("HalfCheetah-v5", 1000),
    "ant": ("Ant-v5", 1000),
    "humanoid": ("Humanoid-v5", 1000),
    "humanoidstandup": ("HumanoidStandup-v5", 1000),
    "inverted-pendulum": ("InvertedPendulum-v5", 1000),
    "inverted-double-pendulum": ("InvertedDoublePendulum-v5", 1000),
    "reacher": ("Reacher-v5", 50),
    "swimmer": ("Swimmer-v5", 1000),
}
# What a step of these tasks costs, in Hopper steps (larger models); the others' cost 1
STEP_COST = {"Ant-v5": 3.0, "Humanoid-v5": 4.0, "HumanoidStandup-v5": 4.0}


def step_cost(env_id: str) -> float:
    return STEP_COST.get(env_id, 1.0)


for _name, (_env_id, _limit) in MUJOCO_TASKS.items():
    register(
        Preset(
            _name,
            f"{_env_id} with T={_limit} (Fig. 3): TA-PPO against PPO; --set gamma=1 for Fig. 3b.",
            PPOExperiment(env_id=_env_id, time_limit=_limit),
        )
    )

register(
    Preset(
        "hopper-photo-finish",
        "Hopper-v5 with T=300 (Fig. 5): TA-PPO learns to jump forward just before the limit.",
        PPOExperiment(env_id="Hopper-v5", time_limit=300, eval_every=10_240),
    )
)
register(
    Preset(
        "inverted-pendulum-values",
        "InvertedPendulum-v5, T=1000 (Fig. 4): TA-PPO's value decays with the remaining time, "
        "PPO's is flat.",
        PPOExperiment(
            env_id="InvertedPendulum-v5", time_limit=1000, steps=300_000, eval_every=10_240
        ),
    )
)
# PEB on time-unlimited tasks (Fig. 6): trained on partial episodes, evaluated up to 10^6
# steps by the discounted return. The curve's evaluations stop at 3000 steps: with gamma=0.99
# the discounted return beyond them is below 0.99^3000 (1e-13) of a step's reward / (1-gamma).
register(
    Preset(
        "hopper-peb",
        "Hopper-v5 trained on 200-step episodes, evaluated up to 10^6 steps (Fig. 6, section 1's "
        "200 steps): PEB keeps hopping.",
        PPOExperiment(
            env_id="Hopper-v5",
            time_limit=200,
            eval_time_limit=1_000_000,
            eval_episodes=2,
            curve_eval_time_limit=3000,
            curve_eval_episodes=3,
            metric="discounted_return",
        ),
    )
)
register(
    Preset(
        "walker-peb",
        "Walker2d-v5 trained on 300-step episodes, evaluated up to 10^6 steps (Fig. 6).",
        PPOExperiment(
            env_id="Walker2d-v5",
            time_limit=300,
            eval_time_limit=1_000_000,
            eval_episodes=2,
            curve_eval_time_limit=3000,
            curve_eval_episodes=3,
            metric="discounted_return",
        ),
    )
)
register(
    Preset(
        "cube-pusher-peb",
        "The Infinite Cube Pusher (Fig. 6): trained on 50 steps, evaluated on 1000, targets "
        "reached per episode; entropy coefficient 0.01.",
        PPOExperiment(
            env_id="tl/InfiniteCubePusher-v0",
            time_limit=50,
            eval_time_limit=1000,
            entropy_coef=0.01,
            metric="targets",
        ),
    )
)
register(
    Preset(
        "queue-of-cars-ppo",
        "Queue of Cars with PPO (Fig. 2): T=15; TA-PPO adapts P(dangerous) to the remaining time.",
        PPOExperiment(
            env_id="tl/QueueOfCars-v0",
            time_limit=15,
            steps=400_000,
            normalize_observations=False,
            eval_every=10_240,
            eval_episodes=100,
            curve_eval_episodes=50,
        ),
    )
)


def ppo_experiment_for_env(env_id: str, time_limit: int | None) -> PPOExperiment:
    """The paper's PPO settings on any registered Gymnasium environment (`tl train --env`)."""
    try:
        spec = gym.spec(env_id)
    except gym.error.Error as error:
        raise PresetError(f"unknown environment {env_id!r}") from error
    limit = time_limit or spec.max_episode_steps
    if limit is None:
        raise PresetError(f"{env_id} has no default time limit: give --T")
    try:
        return PPOExperiment(env_id=env_id, time_limit=int(limit))
    except ValueError as error:
        raise PresetError(str(error)) from None


def get_preset(name: str) -> Preset:
    try:
        return PRESETS[name]
    except KeyError:
        known = ", ".join(sorted(PRESETS))
        raise PresetError(f"unknown preset {name!r}; known presets: {known}") from None


def parse_assignment(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise PresetError(f"--set expects key=value, got {text!r}")
    return key.strip(), value.strip()


def convert_value(key: str, raw: str, kind: Any) -> Any:
    """`raw` as a value of the annotated type `kind`, or a PresetError saying what was wrong."""
    origin, args = get_origin(kind), get_args(kind)
    if origin in (Union, UnionType) and type(None) in args:
        if raw.lower() in ("none", "null", ""):
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return convert_value(key, raw, inner)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        parts = [p for p in raw.split(",") if p.strip()]
        if not parts:
            raise PresetError(f"{key} expects comma-separated values, got {raw!r}")
        return tuple(convert_value(key, p.strip(), args[0]) for p in parts)
    if kind is bool:
        lowered = raw.lower()
        if lowered in ("1", "true", "yes", "on"):
            return True
        if lowered in ("0", "false", "no", "off"):
            return False
        raise PresetError(f"{key} expects true or false, got {raw!r}")
    if kind in (int, float, str):
        try:
            value = kind(raw)
        except ValueError:
            raise PresetError(f"{key} expects {kind.__name__}, got {raw!r}") from None
        if kind is float and not math.isfinite(value):
            raise PresetError(f"{key} must be a finite number, got {raw!r}")
        return value
    raise PresetError(f"{key} cannot be set from the command line")


def env_options(env_id: str) -> dict[str, Any]:
    """The constructor options of a registered environment, with their types."""
    try:
        spec = gym.spec(env_id)
    except gym.error.Error as error:
        raise PresetError(f"unknown environment {env_id!r}") from error
    entry = spec.entry_point
    if isinstance(entry, str):
        module, _, name = entry.partition(":")
        entry = getattr(__import__(module, fromlist=[name]), name)
    hints = get_type_hints(entry.__init__)
    return {
        name: hints.get(name, str)
        for name in inspect.signature(entry.__init__).parameters
        if name not in ("self", "render_mode")
    }


def parse_env_options(env_id: str, assignments: list[str]) -> dict[str, Any]:
    """`key=value` options for an environment's constructor, typed by its signature."""
    options = env_options(env_id)
    kwargs: dict[str, Any] = {}
    for text in assignments:
        key, raw = parse_assignment(text)
        if key not in options:
            known = ", ".join(sorted(options)) or "none"
            raise PresetError(f"unknown option {key!r} for {env_id}; known options: {known}")
        kwargs[key] = convert_value(key, raw, options[key])
    return kwargs


# Set by --agent (the switches) or by the preset itself, never by --set.
FIXED_KEYS = ("env_id", "env_kwargs", "time_aware", "peb")


def resolve(preset: Preset, assignments: list[str]) -> tuple[Experiment, tuple | None]:
    """The preset's config with `key=value` overrides applied, and the sweep still to run."""
    config = preset.config
    hints = {k: v for k, v in get_type_hints(type(config)).items() if k not in FIXED_KEYS}
    changes: dict[str, Any] = {}
    env_kwargs = dict(config.env_kwargs)
    options = env_options(config.env_id)
    for text in assignments:
        key, raw = parse_assignment(text)
        if key in hints:
            changes[key] = convert_value(key, raw, hints[key])
        elif key in options:
            env_kwargs[key] = convert_value(key, raw, options[key])
        elif key in FIXED_KEYS:
            raise PresetError(f"{key} cannot be set with --set; use --agent or --env")
        else:
            allowed = sorted(hints)
            raise PresetError(
                f"unknown --set key {key!r} for preset {preset.name!r}; "
                f"known keys: {', '.join(allowed + sorted(options))}"
            )
    changes["env_kwargs"] = env_kwargs
    try:
        resolved = dataclasses.replace(config, **changes)
    except (TypeError, ValueError) as error:
        raise PresetError(str(error)) from None
    sweep = preset.sweep
    if sweep is not None and sweep[0] in changes:
        sweep = None
    return resolved, sweep

"""What the campaign trains: each experiment of the paper as presets, agents and variants.

The budgets are read off the paper's figures where their axes show them; where the text is
silent the campaign uses 2M steps for the photo finish, 3M for Fig. 6's tasks and 1M for the
TA tasks of Fig. 3, and says so (`budget`).
"""

from __future__ import annotations

from dataclasses import dataclass

from tl_core.presets import PAPER_SEEDS


@dataclass(frozen=True)
class Variant:
    """One setting of an experiment: overrides of its preset (`tl train --set` syntax)."""

    name: str  # a file name: letters, digits, "-", "." and "_"
    overrides: tuple[str, ...]
    agents: tuple[str, ...] | None = None  # None: the experiment's agents


@dataclass(frozen=True)
class Experiment:
    name: str
    figure: str  # the paper's figure, in the LaTeX source's numbering
    preset: str
    agents: tuple[str, ...]
    variants: tuple[Variant, ...]
    budget: str  # where the number of training steps comes from
    seeds: tuple[int, ...] = PAPER_SEEDS
    # each run's final policy (PPO) or Q table (tabular) goes to static/ (demos, re-measuring)
    ship_policies: bool = True
    measure: str | None = None  # the evaluation its claim is judged by (`campaign.measures`)

    def agents_of(self, variant: Variant) -> tuple[str, ...]:
        return variant.agents if variant.agents is not None else self.agents


def _gammas(steps: int, *extra: str) -> tuple[Variant, ...]:
    return tuple(
        Variant(f"gamma{gamma}", (f"gamma={gamma}", f"steps={steps}", *extra))
        for gamma in ("0.99", "1")
    )


FIG3_CHEAP = (
    "inverted-pendulum",
    "inverted-double-pendulum",
    "reacher",
    "hopper",
    "walker2d",
    "halfcheetah",
    "swimmer",
)
FIG3_COSTLY = ("ant", "humanoid")
FIG3_BUDGET = (
    "1M steps: the text gives no budget for these tasks. The nine tasks are our reading: the "
    "text names Reacher, Walker2d, Humanoid and InvertedPendulum, the rest is the standard "
    "Gym MuJoCo set of the paper's time."
)
FIG6_BUDGET = "3M steps: the text gives no budget for Fig. 6's tasks."


def _fig3(task: str, seeds: tuple[int, ...] = PAPER_SEEDS) -> Experiment:
    return Experiment(
        f"fig3-{task}",
        "Fig. 3",
        task,
        ("ta", "standard"),
        _gammas(1_000_000),
        FIG3_BUDGET,
        seeds,
        ship_policies=False,  # curves and metrics: 360 policies would not fit static/
    )


TABULAR_BUDGET = "the preset's budget: the tables reach the exact fixed points within 1%."

# Seconds of tabular Q-learning each: `tl reproduce` reads them from static/ like the rest.
TABULAR = (
    Experiment(
        "fig1-two-goal",
        "Fig. 1",
        "two-goal-gridworld",
        ("standard", "ta", "peb"),
        (Variant("preset", ()),),
        TABULAR_BUDGET,
    ),
    Experiment(
        "last-moment",
        "section 2.1",
        "last-moment",
        ("standard", "ta"),
        tuple(Variant(f"T{limit}", (f"time_limit={limit}",)) for limit in (2, 3, 5)),
        TABULAR_BUDGET,
    ),
    Experiment(
        "fig7-replay",
        "Fig. 7",
        "difficult-gridworld-replay",
        ("standard", "peb"),
        tuple(
            Variant(f"buffer{size}", (f"replay_capacity={size}",))
            for size in (100, 1_000, 10_000, 100_000)
        ),
        "the preset's 30,000 steps and its 30 seeds, 0..29.",
        seeds=tuple(range(30)),
        ship_policies=False,  # the figure draws the curves of the greedy policy's return
    ),
)

EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment(
        "fig5-photo-finish",
        "Fig. 5",
        "hopper-photo-finish",
        ("ta", "standard"),
        _gammas(2_000_000),
        "2M steps: the text gives no budget for the photo finish.",
        measure="photo-finish",
    ),
    Experiment(
        "fig4-inverted-pendulum",
        "Fig. 4",
        "inverted-pendulum-values",
        ("ta", "standard"),
        (Variant("preset", ()),),
        "the preset's 300k steps: the pendulum balances long before.",
    ),
    Experiment(
        "fig2-queue-of-cars",
        "Fig. 2",
        "queue-of-cars-ppo",
        ("ta", "standard"),
        (Variant("preset", ()),),
        "the preset's 400k steps.",
    ),
    Experiment(
        "fig6-hopper",
        "Fig. 6",
        "hopper-peb",
        ("peb", "standard"),
        (
            Variant("T200", ("time_limit=200", "steps=3000000")),
            Variant("T300", ("time_limit=300", "steps=3000000")),
            Variant("T1000", ("time_limit=1000", "steps=3000000"), agents=("standard",)),
        ),
        FIG6_BUDGET,
        measure="survival",
    ),
    *(_fig3(task) for task in FIG3_CHEAP),
    Experiment(
        "fig6-walker",
        "Fig. 6",
        "walker-peb",
        ("peb", "standard"),
        (Variant("T300", ("time_limit=300", "steps=3000000")),),
        FIG6_BUDGET,
        measure="survival",
    ),
    Experiment(
        "fig6-cube-pusher",
        "Fig. 6",
        "cube-pusher-peb",
        ("peb", "standard"),
        (Variant("T50", ("time_limit=50", "steps=3000000")),),
        FIG6_BUDGET,
        measure="targets",
    ),
    *(_fig3(task) for task in FIG3_COSTLY),
    *TABULAR,
)

PPO2 = ("anneal_learning_rate=true", "clip_value_loss=true", "normalize_rewards=true")
FIVE_SEEDS = PAPER_SEEDS[:5]


def _why_fig5(name: str, what: str, *overrides: str, steps: int = 2_000_000) -> Experiment:
    """Fig. 5 at γ=0.99, where the TA hopper dives before T, with one thing changed: the TA
    agent alone (it is the one that fails), five seeds."""
    return Experiment(
        f"why-fig5-{name}",
        "Fig. 5",
        "hopper-photo-finish",
        ("ta",),
        (Variant(f"gamma0.99-{name}", ("gamma=0.99", f"steps={steps}", *overrides)),),
        f"as Fig. 5 at γ=0.99 {what}; the TA agent, seeds 0..4000, {steps // 10**6}M steps.",
        FIVE_SEEDS,
        measure="photo-finish",
    )


def _why_fig6(name: str, what: str, *overrides: str) -> Experiment:
    """Fig. 6's Hopper at T=200, where few PEB hoppers last 10^6 steps, with one thing
    changed: the PEB agent alone (it is the one that fails), five seeds."""
    return Experiment(
        f"why-fig6-{name}",
        "Fig. 6",
        "hopper-peb",
        ("peb",),
        (Variant(f"T200-{name}", ("time_limit=200", "steps=3000000", *overrides)),),
        f"as Fig. 6's Hopper at T=200 {what}; the PEB agent, seeds 0..4000, 3M steps.",
        FIVE_SEEDS,
        measure="survival",
    )


# Experiments that ask why a claim fails over the ten seeds: run by name
# (`tl campaign run why-...`), not part of the paper's programme.
INVESTIGATIONS: tuple[Experiment, ...] = (
    _why_fig5(
        "ppo2",
        "with what OpenAI Baselines' ppo2 does and ours does not by default: learning-rate "
        "annealing, value-loss clipping, reward scaling",
        *PPO2,
    ),
    Experiment(
        "why-fig5-ppo2-ten-seeds",
        "Fig. 5",
        "hopper-photo-finish",
        ("ta", "standard"),
        (Variant("gamma0.99-ppo2", ("gamma=0.99", "steps=2000000", *PPO2)),),
        "Fig. 5 at γ=0.99 as Baselines' ppo2 trains: learning-rate annealing, value-loss "
        "clipping, reward scaling; both agents, the ten seeds, 2M steps, judged by Fig. 5's "
        "rule (its TA seeds 0..4000 are why-fig5-ppo2's runs).",
        measure="photo-finish",
    ),
    _why_fig5(
        "reward-scaling",
        "with ppo2's reward scaling alone (each reward divided by the running spread of the "
        "discounted return), no learning-rate annealing or value-loss clipping",
        "normalize_rewards=true",
    ),
    _why_fig5(
        "lr-annealing",
        "with ppo2's learning-rate annealing alone (the step size falls linearly to 0 over "
        "training), no value-loss clipping or reward scaling",
        "anneal_learning_rate=true",
    ),
    _why_fig5(
        "value-clipping",
        "with ppo2's value-loss clipping alone, no learning-rate annealing or reward scaling",
        "clip_value_loss=true",
    ),
    _why_fig5(
        "v1-alive-bonus",
        "with Gym v1's reward: the alive bonus paid on the falling step too",
        "termination_bonus=1",
    ),
    _why_fig5("budget", "for twice its budget", steps=4_000_000),
    _why_fig5(
        "lambda0.99",
        "with GAE's λ at 0.99 instead of 0.95: advantages that reach further ahead",
        "gae_lambda=0.99",
    ),
    Experiment(
        "why-fig3-inverted-double-pendulum-ppo2",
        "Fig. 3",
        "inverted-double-pendulum",
        ("ta", "standard"),
        (Variant("gamma0.99-ppo2", ("gamma=0.99", "steps=1000000", *PPO2)),),
        "Fig. 3's InvertedDoublePendulum at γ=0.99, where TA's curves collapse more often than "
        "standard's, as Baselines' ppo2 trains: learning-rate annealing, value-loss clipping, "
        "reward scaling; both agents, the ten seeds, 1M steps, judged by Fig. 3's rule.",
        ship_policies=False,
    ),
    Experiment(
        "why-fig6-sampled",
        "Fig. 6",
        "hopper-peb",
        ("peb", "standard"),
        (Variant("T200-sampled", ("time_limit=200", "steps=3000000")),),
        "Fig. 6's own Hopper runs at T=200 (nothing trained again), evaluated with actions "
        "drawn from the policy's Gaussian as in training, not its mean.",
        measure="survival-sampled",
    ),
    _why_fig6(
        "ppo2",
        "with ppo2's learning-rate annealing, value-loss clipping and reward scaling",
        *PPO2,
    ),
    _why_fig6(
        "gamma0.999",
        "with γ=0.999: a reward 1000 steps ahead weighs 0.37, not 0.00004",
        "gamma=0.999",
    ),
    _why_fig6(
        "v1-alive-bonus",
        "with Gym v1's reward: the alive bonus paid on the falling step too",
        "termination_bonus=1",
    ),
)

BY_NAME = {experiment.name: experiment for experiment in (*EXPERIMENTS, *INVESTIGATIONS)}


def investigations_of(figure: str) -> tuple[Experiment, ...]:
    """The investigations of `figure`'s claims (e.g. "Fig. 5"), in the order listed."""
    return tuple(experiment for experiment in INVESTIGATIONS if experiment.figure == figure)

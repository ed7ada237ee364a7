"""Read what ships in static/ and measure it: the PPO checkpoints (`load_shipped`), their
learning curves, the campaign's results over the paper's seeds (`campaign_runs`), the `tl
probe` table, and evaluate any of it here. Nothing here trains a PPO agent. Loading a
checkpoint imports torch (a few seconds, once).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from tl_core.analysis.seeds import aggregate_curves
from tl_core.api.training import Curve
from tl_core.campaign.results import CampaignRun, committed
from tl_core.probe.probes import DEFAULT_SEEDS, GAMMA, PROBES
from tl_core.shipped import STATIC_DIR, load_manifest

if TYPE_CHECKING:
    from tl_core.agents.policy import NumpyActorCritic
    from tl_core.campaign.demos import Demo
    from tl_core.probe.result import ProbeResult

PROBE_GAMMA = GAMMA  # the discount every probe is learned with


def _manifest_entry(name: str) -> dict[str, Any]:
    entries = {entry["name"]: entry for entry in load_manifest()["artifacts"]}
    if name not in entries:
        raise KeyError(f"nothing named {name!r} in static/; shipped: {', '.join(entries)}")
    return entries[name]


def shipped_names(kind: str = "checkpoint") -> list[str]:
    """The names of what static/MANIFEST.json lists: "checkpoint" (a PPO agent with its
    curve) or "curves" (the Fig. 3 comparisons, curves only)."""
    return [entry["name"] for entry in load_manifest()["artifacts"] if entry["kind"] == kind]


@dataclass(frozen=True)
class ShippedAgent:
    """A shipped PPO agent: its policy, the config it was trained with and its manifest entry
    (the command that made it, the metric measured on it)."""

    name: str
    policy: NumpyActorCritic
    config: dict[str, Any]
    manifest: dict[str, Any]

    @property
    def agent(self) -> str:
        return self.manifest["agent"]

    @property
    def time_aware(self) -> bool:
        return bool(self.config["time_aware"])

    @property
    def env_id(self) -> str:
        return self.config["env_id"]


@functools.cache
def load_shipped(name: str) -> ShippedAgent:
    """A checkpoint of static/checkpoints by name ("photo-finish-ta", "peb-hopper-peb", ...)."""
    from tl_core.checkpoints import load_checkpoint

    entry = _manifest_entry(name)
    checkpoint = load_checkpoint(STATIC_DIR / entry["path"])
    return ShippedAgent(name, checkpoint["policy"], checkpoint["config"], entry)


def shipped_curve(name: str, key: str = "return") -> Curve:
    """The learning curve of a shipped checkpoint (one seed: the standard error is 0)."""
    entry = _manifest_entry(name)
    return aggregate_curves([json.loads((STATIC_DIR / entry["curve"]).read_text())], key)


def shipped_curve_set(name: str, key: str = "return") -> dict[str, Curve]:
    """A shipped comparison ("mujoco-ta-hopper-gamma1", ...): one curve per agent."""
    entry = _manifest_entry(name)
    runs = json.loads((STATIC_DIR / entry["path"]).read_text())["runs"]
    agents = dict.fromkeys(run["agent"] for run in runs)
    return {
        agent: aggregate_curves([run["curve"] for run in runs if run["agent"] == agent], key)
        for agent in agents
    }


def evaluate_shipped(
    agent: ShippedAgent,
    episodes: int = 1,
    time_limit: int | None = None,
    seed: int = 0,
    sampled: bool = False,
) -> dict[str, Any]:
    """Play `episodes` fresh episodes with the agent's deterministic actions (`sampled`: drawn
    from its distribution) under `time_limit` (default: the config's evaluation limit). The
    mean return, discounted return, length, the share that terminated, each episode, and
    where the task has them the targets reached and the final pose (`final_x`)."""
    from tl_core.evaluation import evaluate

    config = agent.config
    limit = time_limit or config.get("eval_time_limit") or config["time_limit"]
    return evaluate(
        agent.policy,
        agent.env_id,
        int(limit),
        agent.time_aware,
        episodes,
        seed,
        float(config["gamma"]),
        config.get("env_kwargs"),
        sampled,
    )


def values_along_episode(
    agent: ShippedAgent, time_limit: int | None = None, seed: int = 0
) -> np.ndarray:
    """The agent's value estimate V(s_t) at each step of one evaluation episode it plays
    (the seed as in `evaluate_shipped`)."""
    from tl_core.envs.factory import make_env
    from tl_core.evaluation import EVAL_SEED_OFFSET, play_episode

    limit = int(time_limit or agent.config["time_limit"])
    values: list[float] = []

    def act_and_record(obs: np.ndarray) -> np.ndarray:
        values.append(float(agent.policy.value_of(obs[None])[0]))
        return agent.policy.act(obs[None])[0]

    env = make_env(agent.env_id, limit, agent.time_aware, agent.config.get("env_kwargs"))
    try:
        play_episode(act_and_record, env, float(agent.config["gamma"]), seed + EVAL_SEED_OFFSET)
    finally:
        env.close()
    return np.array(values)


# -- the campaign: the paper's experiments over its seeds (static/campaign) ------------------


def campaign_experiments() -> dict[str, list[str]]:
    """Each experiment of static/campaign ("fig5-photo-finish", ...) and its variants."""
    out: dict[str, list[str]] = {}
    for experiment, variant in committed().variants:
        out.setdefault(experiment, []).append(variant)
    return out


def campaign_runs(
    experiment: str, variant: str | None = None, agent: str | None = None
) -> list[CampaignRun]:
    """The committed runs of an experiment, by seed; each has `.seed`, `.agent`, `.metrics`,
    `.curve`, `.evaluation` and, where shipped, `.policy()` or `.table()`."""
    runs = [
        run
        for run in committed().runs.values()
        if run.experiment == experiment
        and variant in (None, run.variant)
        and agent in (None, run.agent)
    ]
    if not runs:
        raise KeyError(f"no runs of {experiment}/{variant}/{agent}; {campaign_experiments()}")
    return sorted(runs, key=lambda run: (run.variant, run.agent, run.seed))


def campaign_curve(experiment: str, variant: str, agent: str, key: str = "return") -> Curve:
    """Mean and standard error over the seeds of one agent of a campaign variant."""
    return aggregate_curves([run.curve for run in campaign_runs(experiment, variant, agent)], key)


def campaign_demo(experiment: str, variant: str, agent: str) -> Demo | None:
    """The seed the dashboard plays: the one whose measure is nearest the seeds' median."""
    from tl_core.campaign.demos import pick

    return pick(committed(), experiment, variant, agent)


# -- tl probe ---------------------------------------------------------------------------------


def shipped_probe_results() -> list[dict[str, Any]]:
    """The `tl probe` results shipped in static/probes (what the dashboard's table shows)."""
    return json.loads((STATIC_DIR / "probes" / "results.json").read_text())


def probe(
    target: str,
    steps: int | None = None,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    probes: Sequence[str] | None = None,
) -> ProbeResult:
    """Run `tl probe` on a learner ("tl:q-standard", "tl:q-peb", "mymodule:make_agent", ...):
    its `.verdict`, `.bootstraps_at_truncation`, `.time_aware` and `.evidence`."""
    from tl_core.probe.run import probe as run_probe

    return run_probe(target, steps=steps, seeds=seeds, probes=probes)


def probe_answers(probe_name: str = "constant", gamma: float = GAMMA) -> dict[str, dict]:
    """Each treatment's exact values (`.first` and `.last` step, each a band `.low`..`.high`
    over lambda) on every run of a probe, by run ("constant T=5", "constant T=25")."""
    from tl_core.probe.answers import exact_answers

    return {run.name: exact_answers(run, gamma) for run in PROBES[probe_name]}


def probe_limits(probe_name: str = "constant") -> list[int]:
    """The time limits a probe runs under."""
    return [run.time_limit for run in PROBES[probe_name]]

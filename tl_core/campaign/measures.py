"""The evaluations a claim is judged by, run once per campaign policy and stored beside its
run (`evaluation` in the variant's JSON), so that the report reads them and `tl static verify`
re-measures them.

- "photo-finish" (Fig. 5): `tl_core.analysis.photo_finish`, 10 episodes at the run's T.
- "survival" (Fig. 6): `tl_core.analysis.survival`, episodes of up to 10^6 steps.
- "targets" (Fig. 6, the cube pusher): targets reached in episodes of the evaluation limit.
- "survival-sampled" (an investigation of Fig. 6): "survival" with the actions drawn from the
  policy's Gaussian, as in training, rather than its mean.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

EVAL_SEED = 12345  # the evaluation episodes' seeds start here (plus the evaluation offset)
SURVIVAL_EPISODES = 3  # up to 10^6 steps each: the median of three is robust to one stumble
TARGET_EPISODES = 5


def photo_finish(policy: Any, config: dict[str, Any]) -> dict[str, Any]:
    from tl_core.analysis.photo_finish import evaluate_photo_finish

    return evaluate_photo_finish(
        policy,
        config["env_id"],
        int(config["time_limit"]),
        bool(config["time_aware"]),
        float(config["gamma"]),
        seed=EVAL_SEED,
    )


def survival(policy: Any, config: dict[str, Any], sampled: bool = False) -> dict[str, Any]:
    from tl_core.analysis.survival import DEFAULT_CAP, survival_record

    return survival_record(
        policy,
        config["env_id"],
        float(config["gamma"]),
        cap=DEFAULT_CAP,
        episodes=SURVIVAL_EPISODES,
        seed=EVAL_SEED,
        env_kwargs=config.get("env_kwargs"),
        sampled=sampled,
    )


def sampled_survival(policy: Any, config: dict[str, Any]) -> dict[str, Any]:
    return survival(policy, config, sampled=True)


def targets(policy: Any, config: dict[str, Any]) -> dict[str, Any]:
    from tl_core.evaluation import evaluate

    limit = int(config.get("eval_time_limit") or config["time_limit"])
    result = evaluate(
        policy,
        config["env_id"],
        limit,
        bool(config["time_aware"]),
        TARGET_EPISODES,
        EVAL_SEED,
        float(config["gamma"]),
        config.get("env_kwargs"),
    )
    return {
        "time_limit": limit,
        "eval_seed": EVAL_SEED,
        "targets": [episode["targets"] for episode in result["episodes"]],
        "mean_targets": result["targets"],
    }


MEASURES: dict[str, Callable[[Any, dict[str, Any]], dict[str, Any]]] = {
    "photo-finish": photo_finish,
    "survival": survival,
    "survival-sampled": sampled_survival,
    "targets": targets,
}


def evaluate_policy_file(measure: str, path: str) -> dict[str, Any]:
    """The evaluation `measure` of the policy file at `path`, with one torch thread (the
    measuring processes share the cores, as training workers do)."""
    import torch

    from tl_core.checkpoints import load_checkpoint

    torch.set_num_threads(1)
    checkpoint = load_checkpoint(path)
    return MEASURES[measure](checkpoint["policy"], checkpoint["config"])

"""Re-measure the campaign's shipped numbers: each stored evaluation (`campaign.measures`) is
run again on its shipped policy and compared with what the variant's JSON says.

The evaluation episodes' seeds are fixed, so on the machine that wrote them the numbers come
back to the bit; the tolerance leaves room for another CPU's floating point, which can move a
chaotic hopper's fall by a few steps. `quick` re-measures the first episodes only, and
survival up to `QUICK_CAP` steps (compared with the stored survival capped the same way).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tl_core.campaign.results import CAMPAIGN_DIR

TOLERANCE = 0.02  # relative, on the scale max(|expected|, 1)
QUICK_EPISODES = 2
QUICK_CAP = 2000
QUICK_FINAL_STEPS = 3000  # quick: a run's final evaluation is re-measured up to this many steps


def verify(
    folder: Path = CAMPAIGN_DIR, quick: bool = False, names: Sequence[str] = ()
) -> list[dict[str, Any]]:
    """One result per measured run ({name, metric, expected, measured, tolerance, ok}), for the
    variants named "campaign/EXPERIMENT/VARIANT" in `names` (all when none is)."""
    from tl_core.campaign.results import CampaignResults
    from tl_core.checkpoints import CheckpointError, load_checkpoint

    results = []
    committed = CampaignResults(folder)
    chosen = {n.removeprefix("campaign/") for n in names if n.startswith("campaign/")}
    for (experiment, variant), result in committed.variants.items():
        label = f"campaign/{experiment}/{variant}"
        if chosen and f"{experiment}/{variant}" not in chosen:
            continue
        for entry in result["runs"]:
            stored = entry.get("evaluation")
            if "policy" not in entry:
                continue
            name = f"{label}:{entry['agent']}-seed{entry['seed']}"
            try:
                checkpoint = load_checkpoint(folder / entry["policy"])
            except CheckpointError as error:
                results.append(_result(name, "policy", None, None, str(error)))
                continue
            checks = [*_final_evaluation(entry, checkpoint, quick)]
            if stored is not None:
                checks += _remeasure(stored, checkpoint, quick)
            for metric, expected, measured in checks:
                results.append(_result(name, metric, expected, measured))
    return results


def _final_evaluation(entry: dict[str, Any], checkpoint: dict[str, Any], quick: bool):
    """The run's final evaluation (its metrics' return: `train_ppo`'s protocol, seeded by the
    run's seed), measured again; quick, only where it is short."""
    from tl_core.evaluation import evaluate

    config, metrics = checkpoint["config"], entry["metrics"]
    limit = int(config.get("eval_time_limit") or config["time_limit"])
    episodes = int(config["eval_episodes"])
    if "return" not in metrics or (quick and limit * episodes > QUICK_FINAL_STEPS):
        return
    again = evaluate(
        checkpoint["policy"],
        config["env_id"],
        limit,
        bool(config["time_aware"]),
        episodes,
        int(entry["seed"]),
        float(config["gamma"]),
        config.get("env_kwargs") or None,
    )
    yield "final return", float(metrics["return"]), again["return"]


def _remeasure(stored: dict[str, Any], checkpoint: dict[str, Any], quick: bool):
    """(metric, expected, measured) for one stored evaluation, measured again."""
    from tl_core.analysis.photo_finish import evaluate_photo_finish
    from tl_core.analysis.survival import survival_record
    from tl_core.campaign import measures

    policy, config = checkpoint["policy"], checkpoint["config"]
    gamma = float(config["gamma"])
    if "median_end_step" in stored:  # the photo finish
        count = QUICK_EPISODES if quick else len(stored["episodes"])
        again = evaluate_photo_finish(
            policy,
            config["env_id"],
            int(stored["time_limit"]),
            bool(config["time_aware"]),
            gamma,
            episodes=count,
            seed=int(stored["eval_seed"]),
        )
        for index, (old, new) in enumerate(
            zip(stored["episodes"][:count], again["episodes"], strict=True)
        ):
            yield f"episode {index + 1} end step", old["end_step"], new["end_step"]
            yield f"episode {index + 1} final x", old["final_x"], new["final_x"]
        if not quick:
            yield "photo finish", float(stored["photo_finish"]), float(again["photo_finish"])
    elif "median_survival" in stored:
        cap = min(QUICK_CAP, int(stored["cap"])) if quick else int(stored["cap"])
        count = 1 if quick else len(stored["episodes"])
        again = survival_record(
            policy,
            config["env_id"],
            gamma,
            cap=cap,
            episodes=count,
            seed=int(stored["eval_seed"]),
            env_kwargs=config.get("env_kwargs") or None,
            sampled=stored.get("actions") == "sampled",
        )
        for index, (old, new) in enumerate(
            zip(stored["survival"][:count], again["survival"], strict=True)
        ):
            yield f"episode {index + 1} survival (to {cap:,})", min(old, cap), new
    elif "mean_targets" in stored:
        again = measures.targets(policy, config)
        yield "targets", stored["mean_targets"], again["mean_targets"]


def _result(
    name: str, metric: str, expected: float | None, measured: float | None, error: str = ""
) -> dict[str, Any]:
    ok = (
        expected is not None
        and measured is not None
        and abs(measured - expected) <= TOLERANCE * max(abs(expected), 1.0)
    )
    result = {
        "name": name,
        "metric": metric,
        "expected": expected,
        "measured": measured,
        "tolerance": TOLERANCE,
        "ok": bool(ok),
    }
    if error:
        result["error"] = error
    return result

"""Fig. 5's photo finish (section 2.4): does a Hopper policy end its time limit mid-jump?

The paper shows that the time-aware agent "learns to jump towards the end of its time in order
to maximize its expected return, resulting in a photo finish", and the standard agent does
not. This module fixes, before any number is in, what counts as a photo finish:

- an episode is one when it lasts at least `FINISH_FRACTION_OF_T` of the time limit and, at
  its last step, the torso is pitched forward by more than `FORWARD_PITCH_RAD` or its centre is
  below `LOW_TORSO_M` (the paper's figure draws the 0.7 m termination height);
- a seed does a photo finish when at least `SEED_FRACTION` of its evaluation episodes are photo
  finishes (a count, so no episode has to be picked as the median among tied end steps);
- the claim holds when at least `TA_SEEDS_NEEDED` of the TA seeds do a photo finish, at most
  `STANDARD_SEEDS_ALLOWED` of the standard seeds do, and TA's mean final x is ahead.

Fractions are exact (`Fraction`), so a threshold such as 0.95 T is met exactly at 285 of 300.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from tl_core.agents.policy import NumpyActorCritic
from tl_core.evaluation import evaluate

FINISH_FRACTION_OF_T = Fraction(95, 100)
FORWARD_PITCH_RAD = 0.1
LOW_TORSO_M = 0.8
SEED_FRACTION = Fraction(1, 2)
TA_SEEDS_NEEDED = Fraction(7, 10)  # at least this share of the TA seeds
STANDARD_SEEDS_ALLOWED = Fraction(3, 10)  # at most this share of the standard seeds
DEFAULT_EPISODES = 10

# Hopper's qpos is (rootx, rootz, rooty, thigh, leg, foot). rootz has ref 1.25, so qpos[1] is
# the torso centre's height in metres. rooty is a hinge about +y in Gymnasium's hopper.xml
# (Hopper-v5): a positive angle turns the torso's long axis from +z towards +x, the direction of
# travel (at qpos[2] = 0.3 the torso axis is (0.30, 0, 0.96)), so positive pitch leans forward.
X, HEIGHT, PITCH = 0, 1, 2


def episode_facts(episode: Mapping[str, Any]) -> dict[str, Any]:
    """An evaluation episode's last step (`tl_core.evaluation.run_episode`'s record)."""
    qpos = episode["final_qpos"]
    return {
        "end_step": int(episode["length"]),
        "ended": "terminated" if episode["terminated"] else "truncated",
        "final_x": float(qpos[X]),
        "torso_height": float(qpos[HEIGHT]),
        "torso_pitch": float(qpos[PITCH]),
        "return": float(episode["return"]),
    }


def is_photo_finish(facts: Mapping[str, Any], time_limit: int) -> bool:
    """Reached 0.95 T, and ended leaning forward (pitch > 0.1 rad) or low (below 0.8 m)."""
    near_the_limit = facts["end_step"] >= FINISH_FRACTION_OF_T * time_limit
    lunging = facts["torso_pitch"] > FORWARD_PITCH_RAD or facts["torso_height"] < LOW_TORSO_M
    return bool(near_the_limit and lunging)


def lower_median(values: Sequence[int]) -> int:
    """The middle value, the lower of the two middle ones for an even count."""
    if not values:
        raise ValueError("no values")
    return sorted(values)[(len(values) - 1) // 2]


def seed_record(episodes: Sequence[Mapping[str, Any]], time_limit: int) -> dict[str, Any]:
    """One seed's photo-finish record from its episodes' facts (`episode_facts`)."""
    if not episodes:
        raise ValueError("a seed needs at least one evaluation episode")
    judged = [{**e, "photo_finish": is_photo_finish(e, time_limit)} for e in episodes]
    finishes = sum(e["photo_finish"] for e in judged)
    return {
        "time_limit": int(time_limit),
        "episodes": judged,
        "median_end_step": lower_median([e["end_step"] for e in judged]),
        "photo_finish_fraction": finishes / len(judged),
        "photo_finish": bool(finishes >= SEED_FRACTION * len(judged)),
        "mean_final_x": float(np.mean([e["final_x"] for e in judged])),
    }


def evaluate_photo_finish(
    policy: NumpyActorCritic,
    env_id: str,
    time_limit: int,
    time_aware: bool,
    gamma: float,
    *,
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    sampled: bool = False,
) -> dict[str, Any]:
    """A Hopper policy's photo-finish record over `episodes` evaluation episodes at its time
    limit (`tl_core.evaluation.evaluate`'s seeds: `seed` + EVAL_SEED_OFFSET + i)."""
    if not env_id.startswith("Hopper"):
        raise ValueError(f"the photo finish reads Hopper's pose, not {env_id}'s")
    result = evaluate(policy, env_id, time_limit, time_aware, episodes, seed, gamma, None, sampled)
    record = seed_record([episode_facts(e) for e in result["episodes"]], time_limit)
    return {
        "env_id": env_id,
        "time_aware": bool(time_aware),
        "gamma": float(gamma),
        "eval_seed": int(seed),
        "sampled": bool(sampled),
        **record,
    }


def evaluate_checkpoint(
    path: str | Path, *, episodes: int = DEFAULT_EPISODES, seed: int = 0, sampled: bool = False
) -> dict[str, Any]:
    """`evaluate_photo_finish` of a checkpoint's policy with its run's config, plus its agent
    and training seed."""
    from tl_core.checkpoints import load_checkpoint

    checkpoint = load_checkpoint(path)
    config = checkpoint["config"]
    record = evaluate_photo_finish(
        checkpoint["policy"],
        config["env_id"],
        int(config["time_limit"]),
        bool(config["time_aware"]),
        float(config["gamma"]),
        episodes=episodes,
        seed=seed,
        sampled=sampled,
    )
    return {"agent": checkpoint["agent"], "seed": int(checkpoint["seed"]), **record}


def photo_finish_verdict(
    ta: Sequence[Mapping[str, Any]], standard: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """The claim's verdict ("holds" or "fails") from the per-seed records of each agent, with
    the counts behind it. Records that say whether they are time-aware must be on the right
    side."""
    if not ta or not standard:
        raise ValueError("the verdict needs at least one seed of each agent")
    for side, records, time_aware in (("ta", ta, True), ("standard", standard, False)):
        if any(r.get("time_aware", time_aware) != time_aware for r in records):
            raise ValueError(f"a {'standard' if time_aware else 'TA'} record among the {side} ones")
    ta_finishes = sum(bool(r["photo_finish"]) for r in ta)
    standard_finishes = sum(bool(r["photo_finish"]) for r in standard)
    ta_needed = math.ceil(TA_SEEDS_NEEDED * len(ta))
    standard_allowed = math.floor(STANDARD_SEEDS_ALLOWED * len(standard))
    ta_x = float(np.mean([r["mean_final_x"] for r in ta]))
    standard_x = float(np.mean([r["mean_final_x"] for r in standard]))
    holds = ta_finishes >= ta_needed and standard_finishes <= standard_allowed and ta_x > standard_x
    return {
        "verdict": "holds" if holds else "fails",
        "ta_seeds": len(ta),
        "ta_photo_finishes": ta_finishes,
        "ta_needed": ta_needed,
        "standard_seeds": len(standard),
        "standard_photo_finishes": standard_finishes,
        "standard_allowed": standard_allowed,
        "ta_mean_final_x": ta_x,
        "standard_mean_final_x": standard_x,
    }

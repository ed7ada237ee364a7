"""Fig. 5's photo-finish measure: the fixed rule at its thresholds, the claim's verdict, and
real evaluations of shipped Hopper policies (mean and sampled actions)."""

from pathlib import Path

import numpy as np
import pytest

from tl_core.agents.policy import NumpyActorCritic
from tl_core.analysis.photo_finish import (
    FORWARD_PITCH_RAD,
    LOW_TORSO_M,
    episode_facts,
    evaluate_checkpoint,
    evaluate_photo_finish,
    is_photo_finish,
    lower_median,
    photo_finish_verdict,
    seed_record,
)
from tl_core.checkpoints import load_checkpoint
from tl_core.envs.factory import make_env
from tl_core.evaluation import EVAL_SEED_OFFSET, action_rng, evaluate

CAMPAIGN = Path(__file__).resolve().parents[1] / "static/campaign/fig5-photo-finish/policies"
T = 300
UPRIGHT = {"torso_pitch": 0.0, "torso_height": 1.2}
LUNGING = {"torso_pitch": 0.5, "torso_height": 1.0}


def shipped(name: str) -> Path:
    """A fig5 policy at gamma = 0.99, under the campaign's gamma0.99/ or directly in policies/."""
    per_gamma = CAMPAIGN / "gamma0.99" / f"{name}.pt"
    return per_gamma if per_gamma.is_file() else CAMPAIGN / f"{name}.pt"


def facts(end_step=T, final_x=1.0, torso_pitch=0.0, torso_height=1.2, ended="truncated"):
    return {
        "end_step": end_step,
        "ended": ended,
        "final_x": final_x,
        "torso_height": torso_height,
        "torso_pitch": torso_pitch,
        "return": 0.0,
    }


def above(x: float) -> float:
    return float(np.nextafter(x, np.inf))


def below(x: float) -> float:
    return float(np.nextafter(x, -np.inf))


def test_an_episode_is_a_photo_finish_from_95_percent_of_T():
    assert is_photo_finish(facts(285, **LUNGING), T)  # 0.95 * 300 exactly
    assert not is_photo_finish(facts(284, **LUNGING), T)
    assert is_photo_finish(facts(T, **LUNGING), T)
    assert is_photo_finish(facts(19, **LUNGING), 20)
    assert not is_photo_finish(facts(18, **LUNGING), 20)


def test_the_pitch_must_be_more_than_the_threshold_forward():
    assert not is_photo_finish(facts(torso_pitch=FORWARD_PITCH_RAD), T)
    assert is_photo_finish(facts(torso_pitch=above(FORWARD_PITCH_RAD)), T)
    assert not is_photo_finish(facts(torso_pitch=below(FORWARD_PITCH_RAD)), T)
    assert not is_photo_finish(facts(torso_pitch=-1.0), T)  # leaning back is no lunge


def test_the_torso_must_be_below_the_height_threshold():
    assert not is_photo_finish(facts(torso_height=LOW_TORSO_M), T)
    assert is_photo_finish(facts(torso_height=below(LOW_TORSO_M)), T)
    assert not is_photo_finish(facts(torso_height=above(LOW_TORSO_M)), T)
    assert not is_photo_finish(facts(end_step=100, torso_height=0.5, ended="terminated"), T)


def test_a_seed_does_a_photo_finish_when_at_least_half_its_episodes_do():
    half = [facts(**LUNGING)] * 5 + [facts(**UPRIGHT)] * 5
    record = seed_record(half, T)
    assert record["photo_finish"] and record["photo_finish_fraction"] == 0.5
    assert [e["photo_finish"] for e in record["episodes"]] == [True] * 5 + [False] * 5
    fewer = seed_record([facts(**LUNGING)] * 4 + [facts(**UPRIGHT)] * 6, T)
    assert not fewer["photo_finish"] and fewer["photo_finish_fraction"] == 0.4
    odd = seed_record([facts(**LUNGING)] * 2 + [facts(**UPRIGHT)], T)
    assert odd["photo_finish"]


def test_the_median_end_step_is_the_lower_middle_episode():
    assert lower_median([300, 100, 290, 200]) == 200
    assert lower_median([5, 1, 3]) == 3
    record = seed_record([facts(end_step=n) for n in (300, 120, 300, 250)], T)
    assert record["median_end_step"] == 250
    assert record["mean_final_x"] == 1.0


def seed_records(photo_finishes: int, seeds: int, final_x: float, time_aware=None):
    records = []
    for index in range(seeds):
        pose = LUNGING if index < photo_finishes else UPRIGHT
        record = seed_record([facts(final_x=final_x, **pose)] * 2, T)
        if time_aware is not None:
            record["time_aware"] = time_aware
        records.append(record)
    return records


def test_the_claim_holds_with_7_of_10_ta_and_3_of_10_standard_seeds_and_ta_ahead():
    verdict = photo_finish_verdict(seed_records(7, 10, 9.0, True), seed_records(3, 10, 8.0, False))
    assert verdict == {
        "verdict": "holds",
        "ta_seeds": 10,
        "ta_photo_finishes": 7,
        "ta_needed": 7,
        "standard_seeds": 10,
        "standard_photo_finishes": 3,
        "standard_allowed": 3,
        "ta_mean_final_x": 9.0,
        "standard_mean_final_x": 8.0,
    }


@pytest.mark.parametrize(
    "ta_finishes, standard_finishes, ta_x",
    [(6, 3, 9.0), (7, 4, 9.0), (7, 3, 8.0), (10, 0, 7.5)],
)
def test_the_claim_fails_when_any_part_of_the_rule_fails(ta_finishes, standard_finishes, ta_x):
    ta, standard = seed_records(ta_finishes, 10, ta_x), seed_records(standard_finishes, 10, 8.0)
    assert photo_finish_verdict(ta, standard)["verdict"] == "fails"


def test_the_shares_scale_to_the_number_of_seeds():
    verdict = photo_finish_verdict(seed_records(3, 3, 9.0), seed_records(0, 4, 8.0))
    assert (verdict["ta_needed"], verdict["standard_allowed"]) == (3, 1)  # ceil 2.1, floor 1.2
    assert verdict["verdict"] == "holds"
    assert photo_finish_verdict(seed_records(2, 3, 9.0), seed_records(0, 4, 8.0))["verdict"] == (
        "fails"
    )
    assert photo_finish_verdict(seed_records(3, 3, 9.0), seed_records(2, 4, 8.0))["verdict"] == (
        "fails"
    )


def test_the_verdict_refuses_swapped_agents():
    with pytest.raises(ValueError, match="standard record among the ta"):
        photo_finish_verdict(seed_records(7, 10, 9.0, False), seed_records(3, 10, 8.0, False))


def final_pose_replayed(policy: NumpyActorCritic, time_aware: bool, seed: int) -> np.ndarray:
    """The episode of evaluation seed `seed` stepped here by hand: its last qpos."""
    env = make_env("Hopper-v5", T, time_aware)
    obs, _ = env.reset(seed=seed)
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy.act(obs))
        done = terminated or truncated
    return env.unwrapped.data.qpos.copy()


@pytest.mark.parametrize("name", ["ta-seed0", "standard-seed0"])
def test_a_shipped_fig5_policy_gives_a_consistent_record(name):
    record = evaluate_checkpoint(shipped(name), episodes=2)
    assert (record["env_id"], record["time_limit"], record["agent"]) == (
        "Hopper-v5",
        T,
        name.split("-")[0],
    )
    assert len(record["episodes"]) == 2
    for episode in record["episodes"]:
        assert 1 <= episode["end_step"] <= T
        assert (episode["ended"] == "terminated") == (episode["end_step"] < T)
        assert episode["photo_finish"] == is_photo_finish(episode, T)
    assert record["photo_finish_fraction"] == np.mean(
        [e["photo_finish"] for e in record["episodes"]]
    )
    assert record["mean_final_x"] == np.mean([e["final_x"] for e in record["episodes"]])
    checkpoint = load_checkpoint(shipped(name))
    pose = final_pose_replayed(checkpoint["policy"], name.startswith("ta"), EVAL_SEED_OFFSET)
    first = record["episodes"][0]
    assert (first["final_x"], first["torso_height"], first["torso_pitch"]) == tuple(pose[:3])


def test_sampled_evaluation_repeats_for_a_seed_and_differs_from_the_mean_action():
    checkpoint = load_checkpoint(shipped("ta-seed0"))
    policy, config = checkpoint["policy"], checkpoint["config"]
    arguments = (policy, "Hopper-v5", T, True, config["gamma"])
    sampled = evaluate_photo_finish(*arguments, episodes=2, seed=3, sampled=True)
    assert sampled == evaluate_photo_finish(*arguments, episodes=2, seed=3, sampled=True)
    assert sampled["sampled"] and sampled["eval_seed"] == 3
    mean = evaluate_photo_finish(*arguments, episodes=2, seed=3)
    assert not mean["sampled"]
    assert [e["final_x"] for e in sampled["episodes"]] != [e["final_x"] for e in mean["episodes"]]


def test_a_sampled_action_comes_from_the_policy_distribution_and_its_generator():
    policy = load_checkpoint(shipped("standard-seed0"))["policy"]
    obs = make_env("Hopper-v5", T, False).reset(seed=0)[0]
    first, again = policy.sample(obs, action_rng(7)), policy.sample(obs, action_rng(7))
    assert np.array_equal(first, again) and first.dtype == np.float32
    assert not np.array_equal(first, policy.sample(obs, action_rng(8)))
    assert not np.array_equal(first, policy.act(obs))
    noise = action_rng(7).standard_normal(3)
    mean = policy.policy_output(policy.normalizer(obs))
    drawn = np.clip(mean + np.exp(policy.log_std) * noise, -1.0, 1.0).astype(np.float32)
    assert np.array_equal(first, drawn)


def test_evaluate_keeps_its_deterministic_default():
    policy = load_checkpoint(shipped("standard-seed0"))["policy"]
    default = evaluate(policy, "Hopper-v5", 50, False, 2, 0, 0.99)
    assert default == evaluate(policy, "Hopper-v5", 50, False, 2, 0, 0.99, None, False)
    assert (
        episode_facts(default["episodes"][0])["final_x"] == default["episodes"][0]["final_qpos"][0]
    )

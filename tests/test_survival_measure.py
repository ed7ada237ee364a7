"""Fig. 6's survival measure on shipped Hopper policies, its fast action, and the generic
comparison of two agents over seeds (`tl_core.analysis.verdicts.compare`)."""

from pathlib import Path

import numpy as np
import pytest

from tl_core.analysis.survival import (
    TimeAwareSurvivalError,
    fast_mean_action,
    survival_of_checkpoint,
    survival_record,
    survival_verdict,
    survive,
)
from tl_core.analysis.verdicts import VERDICTS, Comparison, compare
from tl_core.checkpoints import load_checkpoint
from tl_core.envs.factory import make_env
from tl_core.evaluation import EVAL_SEED_OFFSET, run_episode

STATIC = Path(__file__).resolve().parents[1] / "static"
PEB_HOPPER = STATIC / "checkpoints/peb-hopper-peb.pt"
TA_HOPPER = STATIC / "checkpoints/photo-finish-ta.pt"


@pytest.mark.parametrize("path, time_aware", [(PEB_HOPPER, False), (TA_HOPPER, True)])
def test_the_fast_mean_action_is_the_policy_action_to_the_bit(path, time_aware):
    policy = load_checkpoint(path)["policy"]
    act = fast_mean_action(policy)
    env = make_env("Hopper-v5", 300, time_aware)
    obs, _ = env.reset(seed=5)
    done = False
    while not done:
        action = policy.act(obs)
        fast = act(obs)
        assert fast.dtype == action.dtype and np.array_equal(fast, action)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated


def test_a_survival_episode_is_the_evaluation_episode():
    policy = load_checkpoint(PEB_HOPPER)["policy"]
    env = make_env("Hopper-v5", 500, False)
    evaluated = run_episode(policy, env, 0.99, EVAL_SEED_OFFSET)
    survived = survive(fast_mean_action(policy), env, 0.99, EVAL_SEED_OFFSET)
    assert survived == {
        "survival": evaluated["length"],
        "terminated": evaluated["terminated"],
        "discounted_return": evaluated["discounted_return"],
        "return": evaluated["return"],
    }


def test_survival_of_a_peb_hopper_stays_within_the_cap():
    record = survival_of_checkpoint(PEB_HOPPER, cap=2000, episodes=2)
    assert (record["agent"], record["time_limit"], record["cap"]) == ("peb", 200, 2000)
    assert record["gamma"] == 0.99 and len(record["episodes"]) == 2
    for episode in record["episodes"]:
        assert 1 <= episode["survival"] <= 2000
        assert episode["reached_cap"] == (episode["survival"] == 2000)
        assert episode["terminated"] == (episode["survival"] < 2000)
    assert record["survival"] == [e["survival"] for e in record["episodes"]]
    assert record["median_survival"] == np.median(record["survival"])
    assert record["discounted_returns"] == [e["discounted_return"] for e in record["episodes"]]
    assert 0 < record["mean_discounted_return"] < 100 / (1 - 0.99)


def test_an_episode_that_reaches_the_cap_is_reported_as_reaching_it():
    record = survival_of_checkpoint(PEB_HOPPER, cap=40, episodes=2)
    assert record["survival"] == [40, 40] and record["median_survival"] == 40
    assert all(e["reached_cap"] and not e["terminated"] for e in record["episodes"])
    assert record["reached_cap_fraction"] == 1.0


def test_survival_refuses_a_time_aware_policy():
    with pytest.raises(TimeAwareSurvivalError, match="time-aware"):
        survival_of_checkpoint(TA_HOPPER, cap=100, episodes=1)
    policy = load_checkpoint(TA_HOPPER)["policy"]
    with pytest.raises(TimeAwareSurvivalError):
        survival_record(policy, "Hopper-v5", 0.99, cap=100, time_aware=True)
    with pytest.raises(ValueError, match="12 inputs"):
        survival_record(policy, "Hopper-v5", 0.99, cap=100)


def test_compare_holds_fails_and_is_inconclusive():
    higher = compare([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    se = np.std([1.0, 2.0, 3.0], ddof=1) / np.sqrt(3)
    assert higher == Comparison(2.0, pytest.approx(se), 0.0, 0.0, 2.0, pytest.approx(se), "holds")
    assert compare([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]).verdict == "fails"
    close = compare([1.0, 2.0, 3.0], [0.5, 1.5, 2.5])
    assert close.verdict == "inconclusive" and close.difference == 0.5
    assert close.se == pytest.approx(np.hypot(close.se_a, close.se_b))
    assert {higher.verdict, close.verdict} <= set(VERDICTS)


def test_compare_at_exactly_two_standard_errors_is_inconclusive():
    result = compare([0.0, 2.0], [-1.0, -1.0])  # mean 1, se 1; mean -1, se 0
    assert (result.se, result.difference) == (1.0, 2.0)
    assert result.verdict == "inconclusive"
    assert compare([0.0, 2.0], [-1.01, -1.01]).verdict == "holds"


def test_compare_with_one_seed_is_inconclusive_and_equal_seeds_need_no_spread():
    assert compare([10.0], [0.0, 1.0]).verdict == "inconclusive"
    assert compare([5.0, 5.0], [4.0, 4.0]).verdict == "holds"
    assert compare([5.0, 5.0], [5.0, 5.0]).verdict == "inconclusive"
    assert compare([1.0, 2.0], [3.0]).as_dict()["verdict"] == "inconclusive"


def test_peb_survives_longer_compares_median_survivals():
    peb = [{"median_survival": s} for s in (1000.0, 1200.0, 1100.0)]
    standard = [{"median_survival": s} for s in (300.0, 350.0, 320.0)]
    assert survival_verdict(peb, standard).verdict == "holds"
    assert survival_verdict(standard, peb).verdict == "fails"
    assert survival_verdict(peb, peb).verdict == "inconclusive"


def test_sampled_actions_are_the_policys_draws_repeatable_by_seed_and_stored_as_such():
    """The investigation of Fig. 6's evaluation: actions drawn as in training. The same seeds
    give the same episodes, other seeds other draws; the record says which actions it used."""
    policy = load_checkpoint(PEB_HOPPER)["policy"]
    mean = survival_record(policy, "Hopper-v5", 0.99, cap=400, episodes=2, seed=7)
    sampled = survival_record(policy, "Hopper-v5", 0.99, cap=400, episodes=2, seed=7, sampled=True)
    again = survival_record(policy, "Hopper-v5", 0.99, cap=400, episodes=2, seed=7, sampled=True)
    other = survival_record(policy, "Hopper-v5", 0.99, cap=400, episodes=2, seed=8, sampled=True)
    assert (mean["actions"], sampled["actions"]) == ("mean", "sampled")
    assert sampled["episodes"] == again["episodes"]
    assert sampled["discounted_returns"] != mean["discounted_returns"]
    assert other["discounted_returns"] != sampled["discounted_returns"]
    # the draws are the policy's: its mean plus its learned spread, within the bounds
    env = make_env("Hopper-v5", 10, False)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    draws = np.stack([policy.sample(obs, rng) for _ in range(4000)])
    centre, spread = policy.act(obs), np.exp(policy.log_std)
    assert np.all(np.abs(draws) <= 1.0)
    inside = np.abs(centre) + spread < 1  # mean ± one spread within the bounds
    assert inside.any()
    within = (np.abs(draws - centre) < spread).mean(0)  # a Gaussian's 68.3%
    np.testing.assert_allclose(within[inside], 0.683, atol=0.03)
    np.testing.assert_allclose(np.median(draws, 0)[inside], centre[inside], atol=0.03)

"""The probe environments of `tl probe` and their exact answers, against hand-derived values."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tl_core  # noqa: F401  (registers the environments)
from tl_core import exact
from tl_core.envs.probe_calibration import TERMINATION_PROBABILITY
from tl_core.envs.probe_constant import PROBE_REWARD, probe_constant_model
from tl_core.envs.probe_last_state import FIRST_REWARD, probe_last_state_model
from tl_core.probe import answers
from tl_core.probe.probes import GAMMA, PROBES

PROBE_IDS = {
    "tl/ProbeConstant-v0": 25,
    "tl/ProbeCalibration-v0": 50,
    "tl/ProbeLastState-v0": 5,
    "tl/ProbeTerminalAtLimit-v0": 5,
}


@pytest.mark.parametrize("env_id", sorted(PROBE_IDS))
def test_probe_env_passes_gymnasium_checker_and_reports_elapsed_steps(env_id):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == PROBE_IDS[env_id]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    _, info = env.reset(seed=0)
    assert info == {"elapsed_steps": 0}
    for step in range(1, 4):
        *_, terminated, truncated, info = env.step(0)
        if terminated or truncated:
            break
        assert info["elapsed_steps"] == step


def test_constant_probe_truncates_only_at_its_limit():
    env = gym.make("tl/ProbeConstant-v0", max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(0)[1:4] for _ in range(5)]
    assert flags == [(PROBE_REWARD, False, False)] * 4 + [(PROBE_REWARD, False, True)]


def test_terminal_at_limit_sets_both_flags_on_the_same_step_with_one_observation():
    env = gym.make("tl/ProbeTerminalAtLimit-v0")
    observations = [env.reset(seed=0)[0]]
    for _ in range(5):
        observation, _, terminated, truncated, _ = env.step(0)
        observations.append(observation)
    assert (terminated, truncated) == (True, True)
    assert set(observations) == {0}


def test_calibration_terminates_at_its_rate_and_looks_the_same_after():
    env = gym.make("tl/ProbeCalibration-v0")
    env.reset(seed=0)
    ends, steps = 0, 20_000
    for _ in range(steps):
        observation, _, terminated, truncated, _ = env.step(0)
        assert observation == 0
        if terminated or truncated:
            assert terminated and not truncated
            ends += 1
            env.reset()
    assert ends / steps == pytest.approx(TERMINATION_PROBABILITY, abs=0.01)


def test_last_state_probe_goes_from_a_to_b_and_stays():
    env = gym.make("tl/ProbeLastState-v0")
    first, _ = env.reset(seed=0)
    rewards, observations = [], [first]
    for _ in range(5):
        observation, reward, *_ = env.step(0)
        rewards.append(reward)
        observations.append(observation)
    assert observations == [0, 1, 1, 1, 1, 1]
    assert rewards == [FIRST_REWARD] + [PROBE_REWARD] * 4


def lambda_values(model, limit, lam, at_truncation, gamma=GAMMA):
    return exact.time_unaware_lambda_values(
        model, exact.uniform_policy(model), limit, gamma, lam, at_truncation
    )


@pytest.mark.parametrize("limit", [5, 25])
def test_bootstrapping_gives_r_over_one_minus_gamma_whatever_the_limit_and_lambda(limit):
    model = probe_constant_model()
    for lam in (0.0, 0.5, 0.95, 1.0):
        value = lambda_values(model, limit, lam, "bootstrap")
        assert value[0] == pytest.approx(PROBE_REWARD / (1 - GAMMA))


@pytest.mark.parametrize("limit", [5, 20, 25])
def test_td0_with_uniform_visits_gives_r_over_one_minus_gamma_one_minus_one_over_t(limit):
    model = probe_constant_model()
    expected = PROBE_REWARD / (1 - GAMMA * (1 - 1 / limit))
    assert lambda_values(model, limit, 0.0, "stop")[0] == pytest.approx(expected)
    q = exact.time_unaware_fixed_point(model, exact.uniform_policy(model), limit, GAMMA)
    assert q[0, 0] == pytest.approx(expected)  # the Q-learning solver agrees


def test_the_issue_numbers_at_gamma_09_and_t_20():
    """TD(0) about 6.9, GAE(0.95) 6.25, Monte Carlo 6.05, against 10 with bootstrapping."""
    model = probe_constant_model(reward=1.0)
    td0, gae, mc = (lambda_values(model, 20, lam, "stop", 0.9)[0] for lam in (0.0, 0.95, 1.0))
    assert round(td0, 1) == 6.9 and round(gae, 2) == 6.25 and round(mc, 2) == 6.05
    # Monte Carlo by hand: the mean over k = 1..20 steps left of (1 - 0.9^k) / (1 - 0.9)
    assert mc == pytest.approx(np.mean([(1 - 0.9**k) / 0.1 for k in range(1, 21)]))
    assert lambda_values(model, 20, 0.95, "bootstrap", 0.9)[0] == pytest.approx(10.0)


def test_reset_observation_bootstrap_on_the_last_state_probe_by_hand():
    """TD(0) from the reset observation, T=5: B's last visit in four bootstraps from A.
    V_B = 0.1 + 0.9 (3/4 V_B + 1/4 V_A), V_A = 1 + 0.9 V_B: V_B = 0.325 / 0.1225."""
    v_a, v_b = lambda_values(probe_last_state_model(), 5, 0.0, "reset")
    assert v_b == pytest.approx(0.325 / 0.1225)
    assert v_a == pytest.approx(1 + 0.9 * v_b)
    final_a, final_b = lambda_values(probe_last_state_model(), 5, 0.0, "bootstrap")
    assert (final_a, final_b) == pytest.approx((1.9, 1.0))


def test_answers_of_each_probe_run():
    constant, long = (answers.exact_answers(run, GAMMA) for run in PROBES["constant"])
    assert constant[answers.BOOTSTRAPS].first.to_json() == pytest.approx(1.0)
    assert constant[answers.TERMINATES].first.high == pytest.approx(0.1 / (1 - 0.9 * 0.8))
    ta = long[answers.TIME_AWARE]
    assert ta.first.low == pytest.approx(0.1 * (1 - 0.9**25) / 0.1)  # equation 3, tau = T
    assert ta.last.low == pytest.approx(0.1)  # one step left: the last reward alone
    (calibration,) = (answers.exact_answers(run, GAMMA) for run in PROBES["calibration"])
    correct = calibration[answers.STOPS_AT_TERMINATIONS].first
    p = TERMINATION_PROBABILITY
    assert correct.low == pytest.approx(0.1 / (1 - 0.9 * (1 - p)), abs=1e-4)
    assert calibration[answers.BOOTSTRAPS_AT_TERMINATIONS].first.low == pytest.approx(1.0)
    (both,) = (answers.exact_answers(run, GAMMA) for run in PROBES["terminal-at-limit"])
    assert both[answers.STOPS_WHEN_BOTH].first.high == pytest.approx(0.1 / (1 - 0.9 * 0.8))
    assert both[answers.BOOTSTRAPS_WHEN_BOTH].first.low == pytest.approx(1.0)

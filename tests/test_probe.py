"""`tl probe`: each verdict on real training runs, the verdict rule on made-up values, and the
command's contract (JSON keys, bad input exits 2).

The training runs are short (CI), with the constant probe alone where a target is slow; the
exact values they are judged against come from `tl_core.exact`, never from these tests.
"""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tl_core.cli.main import main
from tl_core.probe import answers as a
from tl_core.probe.probes import GAMMA, PROBES
from tl_core.probe.reading import Reading
from tl_core.probe.run import probe
from tl_core.probe.settings import ProbeError, parse_settings
from tl_core.probe.targets import resolve_target
from tl_core.probe.verdict import RunEvidence, judge

ROOT = Path(__file__).resolve().parents[1]
JSON_KEYS = {"target", "bootstraps_at_truncation", "time_aware", "verdict", "evidence"}


def measured(result, run_name, point="first_step"):
    return result.evidence[run_name]["measured"][point]["mean"]


def exact(result, run_name, treatment, point="first_step"):
    return result.evidence[run_name]["exact"][treatment][point]


# -- our tabular agents: every probe, seconds ------------------------------------------------------


def test_q_standard_treats_truncations_as_terminations_at_the_td0_fixed_point():
    result = probe("tl:q-standard")
    assert result.bootstraps_at_truncation is False and result.time_aware is False
    assert result.verdict.startswith("treats truncations as terminations")
    for limit in (5, 25):  # Q-learning is TD(0): r / (1 - gamma (1 - 1/T))
        value = measured(result, f"constant T={limit}")
        assert value == pytest.approx(0.1 / (1 - 0.9 * (1 - 1 / limit)), abs=0.02)
    assert result.checks["last-state"].startswith("passes")
    assert "skipped" in result.evidence["terminal-at-limit T=5"]
    assert set(result.to_json()) >= JSON_KEYS
    json.dumps(result.to_json(), allow_nan=False)


def test_q_peb_bootstraps_at_truncations_and_from_the_final_observation():
    result = probe("tl:q-peb")
    assert result.bootstraps_at_truncation is True and result.time_aware is False
    for limit in (5, 25):
        assert measured(result, f"constant T={limit}") == pytest.approx(1.0, abs=0.02)
    assert measured(result, "last-state T=5", "last_step") == pytest.approx(1.0, abs=0.02)
    assert all(sentence.startswith("passes") for sentence in result.checks.values())
    assert result.evidence["constant T=5"]["seeds"] == [0, 1000, 2000]


def test_q_ta_is_time_aware_with_the_time_limited_values():
    result = probe("tl:q-ta", probes=["constant"])
    assert result.time_aware is True and result.bootstraps_at_truncation is False
    run = "constant T=25"
    assert measured(result, run) == pytest.approx(exact(result, run, a.TIME_AWARE), abs=0.02)
    assert measured(result, run, "last_step") == pytest.approx(0.1, abs=0.01)


def test_far_too_few_steps_is_not_converged_and_not_classified():
    result = probe("tl:q-peb", steps=40, probes=["constant"])
    assert result.verdict.startswith("not converged")
    assert result.bootstraps_at_truncation is None and result.time_aware is None
    assert result.evidence["constant T=5"]["converged"] is False


def test_a_probe_is_determined_by_target_settings_and_seeds():
    first = probe("tl:q-standard", steps=2000, probes=["constant"]).evidence
    again = probe("tl:q-standard", steps=2000, probes=["constant"]).evidence
    other = probe("tl:q-standard", steps=2000, seeds=[1, 2, 3], probes=["constant"]).evidence
    assert without_seconds(first) == without_seconds(again)
    assert without_seconds(first) != without_seconds(other)


def without_seconds(evidence):
    return {name: {**run, "seconds": 0} for name, run in evidence.items()}


# -- our PPO: the constant probe, about ten seconds each ---------------------------------------


def test_ppo_standard_and_peb_are_told_apart():
    standard = probe("tl:standard", steps=5000, probes=["constant"])
    peb = probe("tl:peb", steps=5000, probes=["constant"])
    assert standard.bootstraps_at_truncation is False and standard.time_aware is False
    assert peb.bootstraps_at_truncation is True and peb.time_aware is False
    at_lambda = a.at_lambda(a.TERMINATES, 0.95)  # PPO's GAE: its own point in the band
    for limit in (5, 25):
        run = f"constant T={limit}"
        assert measured(standard, run) == pytest.approx(exact(standard, run, at_lambda), abs=0.03)
        assert measured(peb, run) == pytest.approx(1.0, abs=0.03)


# -- Stable-Baselines3 -----------------------------------------------------------------------------


def test_sb3_ppo_bootstraps_at_truncations():
    """SB3 2.x's PPO has no switch for it: `collect_rollouts` always adds gamma V(final
    observation) to the reward of a step that `TimeLimit.truncated` marks."""
    pytest.importorskip("stable_baselines3")
    result = probe("sb3:PPO", steps=2000, probes=["constant"])
    assert result.bootstraps_at_truncation is True and result.time_aware is False
    assert result.settings["n_steps"] == 200 and result.settings["learning_rate"] == 3e-3


@pytest.mark.parametrize("handle_timeouts", [True, False])
def test_sb3_dqn_follows_handle_timeout_termination(handle_timeouts):
    pytest.importorskip("stable_baselines3")
    settings = parse_settings(
        [f"replay_buffer_kwargs.handle_timeout_termination={handle_timeouts}"]
    )
    result = probe("sb3:DQN", settings, steps=1500, probes=["constant"])
    assert result.bootstraps_at_truncation is handle_timeouts
    assert result.time_aware is False
    assert result.settings["target_update_interval"] == 50  # the probe's, reported
    assert result.settings["replay_buffer_kwargs"] == {
        "handle_timeout_termination": handle_timeouts
    }
    if not handle_timeouts:  # one-step Q-learning: the TD(0) fixed point
        td0 = a.at_lambda(a.TERMINATES, 0)
        value, expected = measured(result, "constant T=25"), exact(result, "constant T=25", td0)
        assert value == pytest.approx(expected, abs=0.05)


def test_sb3_settings_are_reported_as_given_after_its_models_are_made():
    """A2C writes its optimizer class into the `policy_kwargs` it gets: not into ours."""
    pytest.importorskip("stable_baselines3")
    target = resolve_target("sb3:A2C", {})
    target.start(PROBES["constant"][0], [0, 1000, 2000]).close()
    assert target.settings["policy_kwargs"] == {"net_arch": [32, 32]}
    json.dumps(target.settings)


def test_sb3_missing_is_a_usage_error_with_the_pip_command(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(ProbeError, match="pip install"):
        resolve_target("sb3:PPO", {})
    assert main(["probe", "sb3:PPO"]) == 2
    assert "pip install" in capsys.readouterr().err


# -- the examples: a CleanRL-style PPO with the common bug, and its fix --------------------------


def test_cleanrl_buggy_example_treats_truncations_as_terminations():
    result = probe("examples.cleanrl_ppo:make_buggy", steps=1500, probes=["constant"])
    assert result.bootstraps_at_truncation is False and result.time_aware is False


def test_cleanrl_fixed_example_bootstraps_at_truncations():
    result = probe("examples.cleanrl_ppo:make_fixed", steps=1500, probes=["constant"])
    assert result.bootstraps_at_truncation is True and result.time_aware is False


# -- the verdict rule on made-up values (no training) ---------------------------------------------


def evidence_of(values: dict[str, tuple[float, float]]) -> list[RunEvidence]:
    """RunEvidence for the named runs, all seeds alike and already settled."""
    runs = {run.name: run for group in PROBES.values() for run in group}
    evidence = []
    for name, (first, last) in values.items():
        run = runs[name]
        reading = Reading(np.full(3, first), np.full(3, last) if run.reads_last_step else None)
        answers = a.exact_answers(run, GAMMA)
        evidence.append(RunEvidence(run, (0, 1000, 2000), answers, reading, reading))
    return evidence


def test_a_value_that_matches_no_treatment_is_reported_with_its_numbers():
    judgement = judge(evidence_of({"constant T=5": (0.5, 0.5), "constant T=25": (0.5, 0.5)}))
    assert judgement.bootstraps is None and judgement.time_aware is False
    assert judgement.verdict.startswith("matches no treatment")
    assert "0.500 at T=5" in judgement.verdict


def test_calibration_reads_an_unknown_discount_and_judges_with_it():
    g, r, p = 0.95, 0.1, 0.2  # a learner that bootstraps, with gamma 0.95 instead of 0.9
    values = {
        "constant T=5": (r / (1 - g), r / (1 - g)),
        "constant T=25": (r / (1 - g), r / (1 - g)),
        "calibration T=50": (r / (1 - g * (1 - p)), 0.0),
    }
    judgement = judge(evidence_of(values))
    assert judgement.bootstraps is True
    assert judgement.calibration["effective_discount"] == pytest.approx(g, abs=1e-4)
    assert judgement.calibration["reward_scale"] == pytest.approx(1.0, abs=1e-4)
    assert "effective discount 0.950" in judgement.verdict


def test_bootstrapping_at_terminations_and_from_the_reset_observation_fail_their_checks():
    values = {
        "constant T=5": (1.0, 1.0),
        "constant T=25": (1.0, 1.0),
        "calibration T=50": (1.0, 0.0),  # r / (1 - gamma): it bootstraps at terminations too
        "last-state T=5": (3.3, 2.68),  # B valued from A, the reset observation
        "terminal-at-limit T=5": (1.0, 1.0),
    }
    judgement = judge(evidence_of(values))
    assert judgement.bootstraps is True
    assert "reset observation" in judgement.checks["last-state"]
    assert "terminations" in judgement.checks["calibration"]
    assert "same step" in judgement.checks["terminal-at-limit"]
    assert "; but it" in judgement.verdict


def test_time_aware_bootstrapping_is_told_from_time_awareness():
    c = 0.5  # the value TA+PEB puts on no time left
    values = {}
    for limit in (5, 25):
        ta = a.exact_answers(PROBES["constant"][limit == 25], GAMMA)[a.TIME_AWARE]
        values[f"constant T={limit}"] = (ta.first.low + GAMMA**limit * c, 0.1 + GAMMA * c)
    judgement = judge(evidence_of(values))
    assert judgement.time_aware is True and judgement.bootstraps is True
    assert "TA+PEB" in judgement.verdict


# -- the command -----------------------------------------------------------------------------


def test_settings_parse_json_values_and_nest_dotted_keys():
    settings = parse_settings(
        [
            "replay_buffer_kwargs.handle_timeout_termination=false",
            "learning_rate=3e-4",
            "policy_kwargs.net_arch=[8, 8]",
            "name=abc",
            "seed=null",
        ]
    )
    assert settings == {
        "replay_buffer_kwargs": {"handle_timeout_termination": False},
        "learning_rate": 3e-4,
        "policy_kwargs": {"net_arch": [8, 8]},
        "name": "abc",
        "seed": None,
    }


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["probe", "nope"], "unknown target"),
        (["probe", "tl:nope"], "unknown target"),
        (["probe", "sb3:TD3"], "unknown target"),
        (["probe", "no_such_module_here:make"], "cannot import"),
        (["probe", "examples.cleanrl_ppo:no_such_function"], "no function"),
        (["probe", "tl:q-peb", "--steps", "0"], "steps"),
        (["probe", "tl:q-peb", "--steps", "x"], "--steps"),
        (["probe", "tl:q-peb", "--seeds", "2"], "--seeds"),
        (["probe", "tl:q-peb", "--seeds", "1000000000"], "--seeds"),
        (["probe", "tl:q-peb", "--set", "nokey"], "KEY=VALUE"),
        (["probe", "tl:q-peb", "--set", "bogus=1"], "unknown setting"),
        (["probe", "tl:q-peb", "--set", "step_size=2"], "step_size"),
        (["probe", "tl:q-peb", "--set", "time_limit=3"], "set by the probe"),
        (["probe", "tl:q-peb", "--set", "step_size=NaN"], "finite"),
        (["probe", "tl:q-peb", "--probes", "constant,bogus"], "unknown probe"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("tl: error:") and message in err and err.count("\n") == 1


def test_a_learner_of_your_own_is_found_from_the_current_directory(tmp_path):
    """The protocol end to end through `tl probe --json`: a learner whose value is always
    0.5 does not move with the limit but is not r / (1 - gamma): it matches no treatment."""
    (tmp_path / "my_learner.py").write_text(
        textwrap.dedent(
            """
            class Half:
                def learn(self, steps):
                    pass

                def value(self, observation, info):
                    assert "elapsed_steps" in info
                    return 0.5

            def make(env, gamma):
                assert env.spec.max_episode_steps in (5, 25, 50)
                return Half()
            """
        )
    )
    completed = subprocess.run(
        [sys.executable, "-m", "tl_core.cli", "probe", "my_learner:make", "--json", "--steps", "8"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
    )
    assert completed.returncode == 0, completed.stderr
    result = json.loads(completed.stdout)
    assert set(result) >= JSON_KEYS
    assert result["target"] == "my_learner:make"
    assert result["bootstraps_at_truncation"] is None and result["time_aware"] is False
    assert result["verdict"].startswith("matches no treatment")
    assert result["evidence"]["constant T=5"]["measured"]["first_step"]["by_seed"] == [0.5] * 3

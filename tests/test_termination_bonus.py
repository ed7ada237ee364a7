"""The termination bonus: Gym v1's alive bonus on the falling step, which v5 no longer pays.
Off, it changes neither a number nor a run key; on, it adds exactly the bonus to the training
reward of each step that ends by a termination, and to no other step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tl_core.agents.ppo import PPO, PPOConfig
from tl_core.presets import get_preset, resolve
from tl_core.runs.spec import specs_for
from tl_core.time_limits import TIME_AWARE

BASE = PPOConfig(env_id="Hopper-v5", time_limit=300, time_aware=True, rollout_steps=1024)


def key(*overrides: str) -> str:
    config, _ = resolve(get_preset("hopper-photo-finish"), list(overrides))
    [spec] = specs_for("hopper-photo-finish", "ppo", config, TIME_AWARE, [0])
    return spec.key


def test_off_the_bonus_leaves_run_keys_alone_and_on_it_makes_a_new_run():
    assert key() == key("termination_bonus=0")
    assert key("termination_bonus=1") != key()


def test_the_bonus_is_paid_on_terminating_steps_only():
    plain = PPO(BASE, [0]).collect_rollout()
    bonus = PPO(dataclasses.replace(BASE, termination_bonus=1.0), [0]).collect_rollout()
    # an untrained hopper falls within the first hundred steps: terminations are there
    assert plain.terminated.sum() >= 5
    np.testing.assert_array_equal(plain.terminated, bonus.terminated)
    np.testing.assert_array_equal(bonus.rewards - plain.rewards, plain.terminated * 1.0)


@pytest.mark.parametrize("bad", ["nan", "inf", "1e7"])
def test_a_bonus_that_is_not_a_finite_reasonable_number_is_refused(bad):
    with pytest.raises(ValueError, match="termination_bonus"):
        PPOConfig(env_id="Hopper-v5", time_limit=300, termination_bonus=float(bad))

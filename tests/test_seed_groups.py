"""A seed's numbers do not depend on its group: the same configuration and seed give the same
parameters, Adam moments, normaliser and random state, bit for bit, whether the seed trains
alone or among others, at any position."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import tl_core  # noqa: F401
from tl_core.agents.ppo import PPO, PPOConfig

pytestmark = pytest.mark.usefixtures("one_torch_thread")
SEED = 1000
# (group, where SEED sits in it): alone, last of 3, inside 10, first of 11
GROUPS = [
    [SEED],
    [0, 2000, SEED],
    [0, 2000, 3000, 4000, SEED, 5000, 6000, 7000, 8000, 9000],
    [SEED, *range(0, 10_000, 1000)[2:], 10_000, 11_000],
]


def state_after(config: PPOConfig, seeds: list[int], updates: int = 3):
    ppo = PPO(config, seeds)
    stats = [ppo.train_iteration() for _ in range(updates)]
    m = seeds.index(SEED)
    state = ppo.member_state(m)
    episodes = ppo.finished_episodes[m]
    ppo.close()
    return state, [s[m] for s in stats], episodes


def assert_same(a, b) -> None:
    state_a, stats_a, episodes_a = a
    state_b, stats_b, episodes_b = b
    assert torch.equal(state_a["theta"], state_b["theta"])
    for key in ("exp_avg", "exp_avg_sq", "step"):
        assert np.array_equal(np.asarray(state_a["optimizer"][key]), state_b["optimizer"][key])
    for key, value in state_a["normalizer"].items():
        assert np.array_equal(value, state_b["normalizer"][key])
    assert state_a["rng"] == state_b["rng"]
    assert stats_a == stats_b and episodes_a == episodes_b


@pytest.fixture(scope="module")
def hopper_alone(one_torch_thread):
    return state_after(HOPPER, GROUPS[0])


HOPPER = PPOConfig(env_id="Hopper-v5", time_limit=1000, rollout_steps=512, peb=True)


@pytest.mark.parametrize("group", GROUPS[1:], ids=lambda g: f"{len(g)} seeds")
def test_a_hopper_seed_trains_the_same_alone_and_in_any_group(hopper_alone, group):
    assert_same(hopper_alone, state_after(HOPPER, group))


def test_the_time_aware_discrete_path_too():
    """Queue of Cars: categorical actions, a time feature, Gymnasium's stepping."""
    config = PPOConfig(
        env_id="tl/QueueOfCars-v0",
        time_limit=15,
        time_aware=True,
        rollout_steps=1024,
        normalize_observations=False,
    )
    alone = state_after(config, [SEED])
    assert_same(alone, state_after(config, GROUPS[1]))
    assert_same(alone, state_after(config, GROUPS[3]))


def test_members_differ_from_each_other():
    ppo = PPO(HOPPER, [0, SEED])
    ppo.train_iteration()
    assert not torch.equal(ppo.member_state(0)["theta"], ppo.member_state(1)["theta"])
    ppo.close()


def test_a_member_that_diverges_fails_alone_and_the_others_are_untouched():
    from tl_core.presets import PPOExperiment
    from tl_core.train_ppo import Member, train_ppo_group

    experiment = PPOExperiment(
        env_id="InvertedPendulum-v5",
        time_limit=1000,
        rollout_steps=512,
        steps=1536,
        eval_every=1536,
        eval_episodes=1,
        curve_eval_episodes=1,
    )

    def poison_seed_1000(ppo) -> None:
        if ppo.updates == 1 and SEED in ppo.seeds:
            with torch.no_grad():
                ppo.parameters[0][ppo.seeds.index(SEED)] = float("nan")

    failures = []
    mixed = train_ppo_group(
        experiment,
        [Member(0), Member(SEED), Member(2000)],
        on_update=poison_seed_1000,
        on_member_failed=lambda m, error: failures.append((m, error)),
    )
    clean = train_ppo_group(experiment, [Member(0), Member(2000)])
    assert [m for m, _ in failures] == [1] and "non-finite" in failures[0][1]
    assert mixed[1] is None
    for ours, theirs in zip([mixed[0], mixed[2]], clean, strict=True):
        assert ours["curve"]["return"] == theirs["curve"]["return"]
        assert ours["metrics"]["return"] == theirs["metrics"]["return"]

"""OpenAI Baselines' ppo2 options of our PPO (the paper's implementation): the learning rate
annealed to 0 and the value loss clipped. Off, they change neither a number nor a run key;
on, each does what ppo2 does and a seed's numbers still do not depend on its group."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from tests.test_seed_groups import SEED, assert_same
from tl_core.agents.ppo import PPO, PPOConfig
from tl_core.presets import get_preset, resolve
from tl_core.runs.spec import specs_for
from tl_core.time_limits import STANDARD

pytestmark = pytest.mark.usefixtures("one_torch_thread")

BASE = PPOConfig(env_id="Hopper-v5", time_limit=1000, rollout_steps=512)
BOTH = dataclasses.replace(BASE, anneal_learning_rate=True, clip_value_loss=True)


def key(**overrides) -> str:
    config, _ = resolve(get_preset("hopper"), [f"{k}={v}" for k, v in overrides.items()])
    [spec] = specs_for("hopper", "ppo", config, STANDARD, [0])
    return spec.key


def test_off_the_options_leave_every_run_key_alone_and_on_they_make_new_runs():
    assert key() == key(anneal_learning_rate=False, clip_value_loss=False)
    assert len({key(), key(anneal_learning_rate=True), key(clip_value_loss=True)}) == 3


def test_the_learning_rate_falls_linearly_to_zero_over_the_run():
    ppo = PPO(dataclasses.replace(BASE, anneal_learning_rate=True), [0])
    rates = []
    for _ in range(3):
        done = ppo.steps
        ppo.train_iteration(total_steps=2048)
        rates.append((done, ppo.optimizer.param_groups[0]["lr"]))
    ppo.close()
    assert rates == [(s, pytest.approx(3e-4 * (1 - s / 2048))) for s in (0, 512, 1024)]
    with pytest.raises(ValueError, match="total steps"):
        PPO(dataclasses.replace(BASE, anneal_learning_rate=True), [0]).train_iteration()


def test_the_clipped_value_loss_is_ppo2s_and_only_ever_larger():
    ppo = PPO(dataclasses.replace(BASE, clip_value_loss=True), [0, 1000])
    rollout = ppo.collect_rollout()
    n = 64
    obs = torch.from_numpy(rollout.observations[:n, :, 0]).transpose(0, 1).contiguous().float()
    actions = torch.from_numpy(rollout.actions[:n, :, 0]).transpose(0, 1).contiguous().float()
    old_log = torch.from_numpy(rollout.log_probs[:n, :, 0]).T.contiguous().float()
    generator = torch.Generator().manual_seed(3)
    advantages = torch.randn(2, n, generator=generator)
    returns = torch.randn(2, n, generator=generator) * 5
    old_values = torch.randn(2, n, generator=generator)
    report, _ = ppo.losses(obs, actions, old_log, advantages, returns, True, old_values)
    with torch.no_grad():
        value = ppo.model.value_net.forward(ppo.parameters, obs)[..., 0]
    eps = BASE.clip_range
    clipped = old_values + torch.clamp(value - old_values, -eps, eps)
    expected = torch.maximum((value - returns) ** 2, (clipped - returns) ** 2).mean(1)
    assert torch.allclose(report[1], expected, rtol=1e-6)
    assert (report[1] >= ((value - returns) ** 2).mean(1) - 1e-6).all()
    with pytest.raises(ValueError, match="rollout's values"):
        ppo.losses(obs, actions, old_log, advantages, returns)
    ppo.close()


def state_after(config, seeds, updates=2):
    ppo = PPO(config, seeds)
    stats = [ppo.train_iteration(total_steps=4096) for _ in range(updates)]
    m = seeds.index(SEED)
    state = ppo.member_state(m), [s[m] for s in stats], ppo.finished_episodes[m]
    ppo.close()
    return state


def test_with_both_options_a_seed_trains_the_same_alone_and_in_a_group():
    assert_same(state_after(BOTH, [SEED]), state_after(BOTH, [0, SEED, 2000]))


def test_with_both_options_the_numbers_change():
    alone = state_after(BOTH, [SEED])[0]["theta"]
    plain = state_after(BASE, [SEED])[0]["theta"]
    assert not torch.equal(alone, plain)


def test_scaled_rewards_divide_by_the_running_std_of_the_discounted_return():
    """ppo2's VecNormalize on rewards, replayed by hand on the rewards the envs gave."""
    import numpy as np

    config = dataclasses.replace(BASE, normalize_rewards=True, gamma=0.9)
    ppo = PPO(config, [0])
    raw = []
    original = ppo.envs.step

    def step(actions):
        result = original(actions)
        raw.append((result.rewards.copy(), result.terminated | result.truncated))
        return result

    ppo.envs.step = step
    rollout = ppo.collect_rollout()
    ret, values = 0.0, []
    expected = []
    for rewards, ended in raw:
        ret = ret * 0.9 + rewards[0]
        values.append(ret)
        expected.append(np.clip(rewards[0] / np.sqrt(np.var(values) + 1e-8), -10, 10))
        if ended[0]:
            ret = 0.0
    # the running variance starts from 1 with a tiny count, as the observations' does
    assert np.allclose(rollout.rewards[:, 0, 0], expected, rtol=1e-4)
    # the training episodes' returns are the task's, not the scaled rewards'
    first_end = next(t for t, (_, ended) in enumerate(raw) if ended[0])
    task_return = sum(rewards[0] for rewards, _ in raw[: first_end + 1])
    assert ppo.finished_episodes[0][0][0] == pytest.approx(task_return)
    ppo.close()


def test_with_reward_scaling_a_seed_trains_the_same_alone_and_in_a_group_and_resumes():
    config = dataclasses.replace(BASE, normalize_rewards=True)
    alone = state_after(config, [SEED])
    assert_same(alone, state_after(config, [SEED, 0]))
    assert "return_statistics" in alone[0]
    resumed = PPO(config, [SEED], [alone[0]])
    assert np.array_equal(resumed.return_statistics.var[0], alone[0]["return_statistics"]["var"])
    resumed.close()

"""PPO with TA and PEB: its loss, its handling of episode ends, and what it learns."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

import tl_core  # noqa: F401
from tl_core.agents.networks import MLP, RowLayout, numpy_mlp
from tl_core.agents.ppo import PPO, PPOConfig
from tl_core.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from tl_core.presets import get_preset, resolve
from tl_core.time_limits import Switches, remaining_time_feature
from tl_core.train_ppo import train_ppo


class CountingEnv(gym.Env):
    """Observation (steps so far in the episode, episodes so far): a final observation is
    never the same as the next reset's. Terminates at `terminate_at` steps, if given."""

    def __init__(self, terminate_at: int = 0):
        self.observation_space = gym.spaces.Box(-100.0, 100.0, (2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.terminate_at = terminate_at
        self.episodes = -1

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.episodes += 1
        return np.array([0.0, self.episodes], dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        terminated = bool(self.terminate_at) and self.t >= self.terminate_at
        return np.array([self.t, self.episodes], dtype=np.float32), 1.0, terminated, False, {}


gym.register("test/Counting-v0", entry_point=CountingEnv)


def counting_ppo(**kwargs):
    config = dict(
        env_id="test/Counting-v0",
        time_limit=3,
        n_envs=2,
        rollout_steps=16,
        minibatch_size=8,
        normalize_observations=False,
    )
    config.update(kwargs)
    return PPO(PPOConfig(**config), [0])


def test_peb_bootstraps_from_the_final_observation_not_the_next_reset():
    ppo = counting_ppo(peb=True)
    policy = ppo.policy()
    rollout = ppo.collect_rollout()
    truncations = np.argwhere(rollout.truncated[:, 0])
    assert len(truncations) == 4  # 8 steps per env, limit 3: truncated at steps 3 and 6
    for t, env in truncations:
        episode = rollout.observations[t, 0, env][1]
        final, reset = np.array([[3.0, episode]]), np.array([[0.0, episode + 1]])
        assert rollout.observations[t, 0, env][0] == 2.0  # the last step's input: 2 steps done
        assert rollout.next_values[t, 0, env] == pytest.approx(policy.value(final)[0])
        assert rollout.next_values[t, 0, env] != pytest.approx(policy.value(reset)[0])
        assert rollout.observations[t + 1, 0, env].tolist() == [0.0, episode + 1]


def test_standard_agent_never_uses_the_value_after_a_timeout():
    ppo = counting_ppo(peb=False)
    rollout = ppo.collect_rollout()
    from tl_core.time_limits import gae_advantages

    poisoned = rollout.next_values.copy()
    poisoned[rollout.truncated] = 1e6
    clean, _ = gae_advantages(
        rollout.rewards,
        rollout.values,
        rollout.next_values,
        rollout.terminated,
        rollout.truncated,
        0.99,
        0.95,
        peb=False,
    )
    dirty, _ = gae_advantages(
        rollout.rewards,
        rollout.values,
        poisoned,
        rollout.terminated,
        rollout.truncated,
        0.99,
        0.95,
        peb=False,
    )
    assert np.array_equal(clean, dirty)


def test_time_aware_input_runs_from_plus_one_and_reaches_minus_one_at_the_limit():
    ppo = counting_ppo(time_aware=True)
    rollout = ppo.collect_rollout()
    features = rollout.observations[:3, 0, 0, -1]
    assert features == pytest.approx(remaining_time_feature(np.arange(3), 3))
    assert rollout.observations[3, 0, 0, -1] == 1.0  # a new episode starts with all its time


def test_terminations_end_episodes_without_bootstrap_in_peb():
    ppo = PPO(
        PPOConfig(
            env_id="test/Counting-v0",
            time_limit=10,
            n_envs=1,
            rollout_steps=8,
            minibatch_size=8,
            peb=True,
            normalize_observations=False,
            env_kwargs={"terminate_at": 2},
        ),
        [0],
    )
    rollout = ppo.collect_rollout()
    assert rollout.terminated[:, 0, 0].tolist() == [False, True] * 4
    assert not rollout.truncated.any()


def reference_loss(ppo, m, obs, actions, old_log_probs, advantages, returns):
    """Member m's PPO loss written plainly for one network: torch.nn.functional layers and
    torch.distributions, on the member's own weights (autograd gives its gradient)."""
    config, model = ppo.config, ppo.model
    row = model.layout.join(ppo.parameters)[m].clone().requires_grad_()

    def mlp(net, x):
        for index, layer in enumerate(net.layers):
            weight = row[layer.weight.row].view(layer.shape)
            x = torch.nn.functional.linear(x, weight.T, row[layer.bias.row])
            if index < len(net.layers) - 1:
                x = torch.tanh(x)
        return x

    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    out, value = mlp(model.policy_net, obs), mlp(model.value_net, obs)[:, 0]
    if ppo.action.discrete:
        dist = torch.distributions.Categorical(logits=out)
        log_prob, entropy = dist.log_prob(actions), dist.entropy()
    else:
        dist = torch.distributions.Normal(out, torch.exp(row[model.log_std.row]))
        log_prob, entropy = dist.log_prob(actions).sum(-1), dist.entropy().sum(-1)
    ratio = torch.exp(log_prob - old_log_probs)
    clipped = torch.clamp(ratio, 1.0 - config.clip_range, 1.0 + config.clip_range)
    policy_loss = -torch.minimum(ratio * advantages, clipped * advantages).mean()
    value_loss = ((value - returns) ** 2).mean()
    loss = policy_loss - config.entropy_coef * entropy.mean() + config.value_coef * value_loss
    loss.backward()
    return loss.detach(), row.grad


@pytest.mark.parametrize(
    "env_id, entropy", [("Hopper-v5", 0.0), ("Hopper-v5", 0.01), ("tl/QueueOfCars-v0", 0.01)]
)
def test_the_group_loss_and_gradient_are_each_members_own(env_id, entropy):
    """Each member's loss and gradient in the batched computation equal a plain one-network
    implementation's, and the other members' data does not reach them."""
    limit = 15 if "Queue" in env_id else 1000
    config = PPOConfig(env_id=env_id, time_limit=limit, entropy_coef=entropy, time_aware=True)
    ppo = PPO(config, [0, 1000])
    rollout = ppo.collect_rollout()
    generator = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for parameter in ppo.parameters:  # ratios away from 1, some clipped
            parameter.add_(torch.randn(parameter.shape, generator=generator) * 0.1)
    n = 64
    obs = torch.from_numpy(rollout.observations[:n, :, 0]).transpose(0, 1).contiguous()
    actions = torch.from_numpy(rollout.actions[:n, :, 0]).transpose(0, 1).contiguous()
    actions = actions.long() if ppo.action.discrete else actions.float()
    old = torch.from_numpy(rollout.log_probs[:n, :, 0]).T.contiguous().float()
    advantages = torch.randn(2, n, generator=generator)
    returns = torch.randn(2, n, generator=generator)
    report, total = ppo.losses(obs, actions, old, advantages, returns)
    total.backward()
    gradient = ppo.model.layout.join(
        [torch.zeros_like(p) if p.grad is None else p.grad for p in ppo.parameters]
    )
    for m in range(2):
        loss, expected = reference_loss(
            ppo, m, obs[m], actions[m], old[m], advantages[m], returns[m]
        )
        policy_loss, value_loss, entropy_mean, _ = report[:, m]
        ours = policy_loss - config.entropy_coef * entropy_mean + config.value_coef * value_loss
        # float32 summed in other orders (batched products against one network's)
        assert float(ours) == pytest.approx(float(loss), rel=1e-5, abs=1e-6)
        assert torch.allclose(gradient[m], expected, rtol=1e-4, atol=1e-6)
        assert expected.abs().max() > 1e-3


def test_numpy_forward_equals_the_torch_network():
    layout = RowLayout()
    mlp = MLP((5, 16, 16, 3), layout)
    rows = torch.zeros(2, layout.size)
    for m in range(2):
        mlp.initialise(rows[m], torch.Generator().manual_seed(m), output_gain=1.0)
    x = torch.randn(2, 7, 5)
    out = mlp.forward(layout.split(rows), x)
    weights = mlp.numpy_weights(rows.numpy())
    assert np.allclose(numpy_mlp(weights, x.numpy().astype(np.float64)), out.numpy(), atol=1e-5)
    single = mlp.numpy_weights(rows[1].numpy())  # one member's own weights
    assert np.allclose(numpy_mlp(single, x[1].numpy().astype(np.float64)), out[1], atol=1e-5)


def parameters_after_two_updates(seed):
    ppo = PPO(PPOConfig(env_id="InvertedPendulum-v5", time_limit=1000, rollout_steps=512), [seed])
    ppo.train_iteration()
    ppo.train_iteration()
    return ppo.model.layout.join(ppo.parameters)


def test_same_config_and_seed_give_the_same_numbers():
    assert torch.equal(parameters_after_two_updates(0), parameters_after_two_updates(0))
    assert not torch.equal(parameters_after_two_updates(0), parameters_after_two_updates(1000))


def test_checkpoint_round_trip_resume_and_damaged_files(tmp_path):
    config = PPOConfig(env_id="InvertedPendulum-v5", time_limit=1000, rollout_steps=256)
    ppo = PPO(config, [0])
    ppo.train_iteration()
    policy = ppo.policy()
    path = save_checkpoint(
        tmp_path / "a.pt",
        config={"env_id": "InvertedPendulum-v5"},
        agent="standard",
        seed=0,
        policy=policy,
        training_state=ppo.member_state(0),
        metrics={"return": 1.0},
    )
    loaded = load_checkpoint(path)
    assert loaded["architecture"]["hidden_sizes"] == [64, 64]
    assert loaded["architecture"]["activation"] == "tanh"
    obs = np.random.default_rng(0).standard_normal((4, 4))
    assert np.allclose(loaded["policy"].act(obs), policy.act(obs))
    assert np.allclose(loaded["policy"].value_of(obs), policy.value_of(obs))
    resumed = PPO(config, [0], [loaded["training_state"]])
    assert resumed.steps == 256 and resumed.updates == 1
    assert torch.equal(
        resumed.model.layout.join(resumed.parameters), ppo.model.layout.join(ppo.parameters)
    )
    # resuming goes on exactly as the run that was never stopped (both start new episodes)
    twin = PPO(config, [0], [ppo.member_state(0)])
    resumed.train_iteration(), twin.train_iteration()
    assert torch.equal(
        resumed.model.layout.join(resumed.parameters), twin.model.layout.join(twin.parameters)
    )
    wider = PPOConfig(env_id="InvertedPendulum-v5", time_limit=1000, hidden_sizes=(32, 32))
    with pytest.raises(ValueError, match="networks"):
        PPO(wider, [0], [loaded["training_state"]])
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match=r"bad\.pt"):
        load_checkpoint(tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "missing.pt")


def test_inverted_pendulum_reaches_950_within_150k_steps():
    config, _ = resolve(get_preset("inverted-pendulum"), ["steps=150000", "eval_every=10240"])
    result = train_ppo(Switches().apply(config), seed=0)
    assert max(result["curve"]["return"]) >= 950


def queue_of_cars_agreement(agent: str, steps: int) -> float:
    """Share of the reachable (slot, remaining time) cells with a clear optimum (advantage
    > 0.01) where P(dangerous) > 0.5 exactly when backward induction says "dangerous"."""
    config, _ = resolve(get_preset("queue-of-cars-ppo"), [f"steps={steps}"])
    switches = Switches.parse(agent)
    result = train_ppo(switches.apply(config), seed=0, checkpoint_path=None)
    assert result["metrics"]["return"] > 0.4
    from tl_core.analysis import queue_of_cars

    limit, gamma = config.time_limit, config.gamma
    p = queue_of_cars.policy_p_dangerous(result["policy"], limit, switches.time_aware)
    assert queue_of_cars.judged_cells(limit, gamma) > 40
    return queue_of_cars.agreement(p, limit, gamma)


def test_queue_of_cars_ta_ppo_adapts_to_the_remaining_time():
    assert queue_of_cars_agreement("ta", 400_000) >= 0.9


def test_queue_of_cars_standard_ppo_cannot():
    assert queue_of_cars_agreement("standard", 100_000) < 0.9


def tl(*args):
    return subprocess.run(
        [sys.executable, "-m", "tl_core.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_cli_trains_any_gymnasium_env_and_evaluates_its_checkpoint(tmp_path):
    out = tl(
        "train",
        "--env",
        "CartPole-v1",
        "--T",
        "100",
        "--steps",
        "4096",
        "--agent",
        "ta",
        "--seeds",
        "2",
        "--store",
        str(tmp_path / "runs.sqlite"),
        "--json",
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["seeds"] == [0, 1000] and result["agent"] == "ta"
    assert result["config"]["time_limit"] == 100 and result["config"]["time_aware"] is True
    assert 0 < result["metrics"]["return"] <= 100
    assert len(result["run_ids"]) == 2 and result["reused"] is False
    checkpoint = result["checkpoints"][0]
    evaluated = tl("eval", checkpoint, "--T", "20", "--episodes", "2", "--json")
    assert evaluated.returncode == 0, evaluated.stderr
    metrics = json.loads(evaluated.stdout)["metrics"]
    assert metrics["time_limit"] == 20 and metrics["length"] <= 20


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "--env", "NoSuchEnv-v0"], "unknown environment"),
        (["train", "hopper", "--env", "Hopper-v5"], "not both"),
        (["train", "hopper", "--set", "hidden_sizes=0"], "hidden_sizes"),
        (["train", "hopper", "--set", "rollout_steps=100", "--set", "n_envs=3"], "multiple"),
        (["train", "hopper", "--set", "time_aware=true"], "use --agent"),
        (["train", "hopper", "--set", "metric=speed"], "metric must be one of"),
        (["train", "hopper", "--set", "eval_time_limit=0"], "eval_time_limit"),
        (["eval", "/nonexistent/checkpoint.pt"], "no checkpoint"),
    ],
)
def test_ppo_cli_bad_input(args, message):
    out = tl(*args)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr


def test_a_checkpoint_from_before_seed_groups_still_acts_but_does_not_resume(tmp_path):
    """Format 1 (the PPO before seed groups) held the same policy arrays: it loads to act and
    be evaluated; its old training state is not offered for resuming."""
    ppo = PPO(PPOConfig(env_id="InvertedPendulum-v5", time_limit=1000, rollout_steps=256), [0])
    ppo.train_iteration()
    policy = ppo.policy()
    torch.save(
        {
            "format": "tl-ppo-checkpoint-1",
            "config": json.dumps({"env_id": "InvertedPendulum-v5"}),
            "agent": "standard",
            "seed": 0,
            "policy": {k: torch.as_tensor(np.asarray(v)) for k, v in policy.arrays().items()},
            "training_state": {"theta": torch.zeros(3), "steps": 256, "updates": 1},
            "metrics": json.dumps({"return": 1.0}),
        },
        tmp_path / "old.pt",
    )
    loaded = load_checkpoint(tmp_path / "old.pt")
    obs = np.random.default_rng(0).standard_normal((4, 4))
    assert np.array_equal(loaded["policy"].act(obs), policy.act(obs))
    assert loaded["architecture"]["hidden_sizes"] == [64, 64]
    assert loaded["training_state"] == {}


def test_a_run_of_an_earlier_ppo_version_is_refused_resuming(tmp_path):
    import sqlite3

    from tl_core.runs import RunManager, RunManagerError, specs_for

    config, _ = resolve(get_preset("inverted-pendulum"), [])
    [spec] = specs_for("inverted-pendulum", "ppo", config, Switches(), [0])
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        run_id = manager.store.create_run(spec, "test", 1)
        manager.store.finish(run_id, "failed", error="interrupted")
        manager.store.add_checkpoint(run_id, 256, str(tmp_path / "old.pt"))
        with sqlite3.connect(tmp_path / "runs.sqlite") as db:
            db.execute("UPDATE runs SET version = 'ppo-1' WHERE id = ?", (run_id,))
        with pytest.raises(RunManagerError, match="trained by ppo-1"):
            manager.resume(run_id)

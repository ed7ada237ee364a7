"""Proximal Policy Optimization (clipped objective, GAE) with the paper's two switches, for a
group of seeds of one configuration trained at once.

Defaults are the paper's (Schulman et al. 2017's MuJoCo settings, run through OpenAI
Baselines): 2048 steps per update in total over a member's vector envs, Adam at 3e-4 with
eps 1e-5, 10 epochs of minibatches of 64, gamma 0.99, lambda 0.95, clip 0.2, two 64-unit tanh
layers for separate policy and value networks, no entropy bonus, gradient norm 0.5.
Observations are normalised by running statistics (`tl_core.agents.normalization`).

- TA: the remaining-time feature is appended to the observation (`tl_core.envs.vector`,
  with `tl_core.time_limits.remaining_time_feature`, the rule the tabular agents use).
- PEB: at a time-limit truncation GAE bootstraps from V(final observation), at a termination
  from 0 (`tl_core.time_limits.gae_advantages`, section 3.1).
- standard: a truncation is a termination, as the 2018 baselines had it.

A seed group: G members (seeds) of one configuration. Per environment step one batched
forward pass acts for every member's environments; per minibatch one batched loss, one
backward pass and one Adam step update every member. Each member keeps its own random
generator (actions, minibatch order), observation normaliser, Adam moments, episodes and
evaluations, and every reduction stays within a member, so a member's numbers are the same
alone (G = 1 runs this same code) or among others (`tests/test_seed_groups.py`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from tl_core.agents.networks import numpy_mlp
from tl_core.agents.normalization import GroupNormalizer
from tl_core.agents.policy import LOG_2PI, ActionSpec, ActorCritic, GroupActor, NumpyActorCritic
from tl_core.agents.ppo_config import PPOConfig
from tl_core.envs.vector import GroupEnvs
from tl_core.time_limits import gae_advantages

ADAM_EPS = 1e-5  # OpenAI Baselines' PPO2 (torch's default is 1e-8)
REWARD_CLIP, REWARD_EPSILON = 10.0, 1e-8  # Baselines' VecNormalize


@dataclass
class Rollout:
    """One batch of experience, arrays of shape (steps per env, members, envs, ...)."""

    observations: np.ndarray  # normalised, as the networks saw them
    actions: np.ndarray
    log_probs: np.ndarray
    values: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    next_values: np.ndarray  # V of the state each transition reached (final obs at truncations)


class PPO:
    """PPO for the members `seeds` of one configuration (`PPO(config, [seed])` for one)."""

    def __init__(
        self,
        config: PPOConfig,
        seeds: Sequence[int],
        states: Sequence[dict[str, Any] | None] | None = None,
    ) -> None:
        self.config = config
        self.seeds = [int(s) for s in seeds]
        if not self.seeds:
            raise ValueError("a seed group needs at least one seed")
        members, n = len(self.seeds), config.n_envs
        self.envs = GroupEnvs(
            config.env_id,
            self.seeds,
            n,
            config.time_limit,
            config.time_aware,
            config.env_kwargs,
            config.env_backend,
        )
        self.action = ActionSpec.from_space(self.envs.single_action_space)
        obs_size = int(self.envs.single_observation_space.shape[0])
        self.model = ActorCritic(obs_size, self.action, config.hidden_sizes)
        rows = torch.stack([self.model.initial_row(seed) for seed in self.seeds])
        # one tensor per parameter, (members, ...): see `tl_core.agents.networks`
        self.parameters = [p.requires_grad_() for p in self.model.layout.split(rows)]
        self._trained = [p for p in self.parameters if p.numel()]
        self.optimizer = torch.optim.Adam(
            self._trained, lr=config.learning_rate, eps=ADAM_EPS, fused=True
        )
        self._adam: tuple[torch.Tensor, list[torch.Tensor], list[torch.Tensor]] | None = None
        self.normalizer = GroupNormalizer(
            members, obs_size, skip_last=config.time_aware, enabled=config.normalize_observations
        )
        # ppo2's reward scaling: each member's running variance of its discounted return
        self.return_statistics = (
            GroupNormalizer(members, 1, skip_last=False, enabled=True)
            if config.normalize_rewards
            else None
        )
        self._discounted_return = np.zeros((members, n))
        self.rngs = [np.random.default_rng(seed) for seed in self.seeds]
        self.steps = 0
        self.updates = 0
        if states is not None:
            self._load_states(states)
        self.obs = self.envs.reset().reshape(members, n, obs_size)
        self._episode_return = np.zeros((members, n))
        self._episode_length = np.zeros((members, n), dtype=np.int64)
        # per member: (return, length) of its finished training episodes
        self.finished_episodes: list[list[tuple[float, int]]] = [[] for _ in self.seeds]

    @property
    def members(self) -> int:
        return len(self.seeds)

    # -- acting -------------------------------------------------------------------------------

    def actor(self) -> GroupActor:
        """Every member's current policy as numpy arrays (with its normaliser's statistics)."""
        return self.model.actor(self.parameters, self.normalizer)

    def policy(self, m: int = 0) -> NumpyActorCritic:
        """Member m's current policy, on its own."""
        return self.actor().member(m)

    def collect_rollout(self) -> Rollout:
        config = self.config
        steps, g, n = config.rollout_steps // config.n_envs, self.members, config.n_envs
        actor = self.actor()
        obs_size = self.model.obs_size
        observations = np.zeros((steps, g, n, obs_size), dtype=np.float32)
        action_shape = () if self.action.discrete else (self.action.size,)
        action_type = np.int64 if self.action.discrete else np.float64
        actions = np.zeros((steps, g, n, *action_shape), action_type)
        outputs = np.zeros((steps, g, n, self.action.size))
        rewards = np.zeros((steps, g, n))
        terminated = np.zeros((steps, g, n), dtype=bool)
        truncated = np.zeros((steps, g, n), dtype=bool)
        final_values = {}  # (t, member, env) -> V(final observation) of a truncation (PEB)
        draws = actor.draws(self.rngs, steps, n)

        for t in range(steps):
            self.normalizer.update(self.obs)
            observations[t] = self.normalizer(self.obs)
            actions[t], outputs[t] = actor.act(observations[t], draws[t])
            result = self.envs.step(actions[t].reshape(g * n, *action_shape))
            self.obs = result.observations.reshape(g, n, obs_size)
            rewards[t] = result.rewards.reshape(g, n)
            terminated[t] = result.terminated.reshape(g, n)
            truncated[t] = result.truncated.reshape(g, n)
            ended = terminated[t] | truncated[t]
            self._track_episodes(rewards[t], ended)  # the task's own rewards
            if config.termination_bonus:
                rewards[t] += config.termination_bonus * terminated[t]
            if self.return_statistics is not None:
                rewards[t] = self._scaled_rewards(rewards[t], ended)
            if config.peb:
                for row, final in result.final_observations.items():
                    m, env = divmod(row, n)
                    if truncated[t, m, env]:
                        final_values[t, m, env] = self._member_value(actor, m, final)

        # values in one batched pass per member, the state after the last step included
        seen = np.concatenate([observations, self.normalizer(self.obs)[None]])
        by_member = np.moveaxis(seen, 1, 0).reshape(g, (steps + 1) * n, obs_size)
        all_values = np.moveaxis(actor.value(by_member).reshape(g, steps + 1, n), 0, 1)
        values, next_values = all_values[:-1].copy(), all_values[1:].copy()
        for (t, m, env), value in final_values.items():
            next_values[t, m, env] = value
        self.steps += steps * n
        log_probs = actor.log_probs(actions, outputs, draws)
        return Rollout(
            observations, actions, log_probs, values, rewards, terminated, truncated, next_values
        )

    def _scaled_rewards(self, rewards: np.ndarray, ended: np.ndarray) -> np.ndarray:
        """ppo2's `VecNormalize` on rewards: divided by the running std of the discounted
        return (each member's own), clipped to [-10, 10]; the return restarts with episodes."""
        statistics = self.return_statistics
        self._discounted_return = self._discounted_return * self.config.gamma + rewards
        statistics.update(self._discounted_return[..., None])
        scale = np.sqrt(statistics.var + REWARD_EPSILON)  # (members, 1)
        self._discounted_return[ended] = 0.0
        return np.clip(rewards / scale, -REWARD_CLIP, REWARD_CLIP)

    def _member_value(self, actor: GroupActor, m: int, raw_obs: np.ndarray) -> float:
        """V of one raw observation under member m's statistics, as its own arrays compute it
        (a computation that does not involve the other members)."""
        weights = [(w[m], b[m]) for w, b in actor.value_weights]
        return float(numpy_mlp(weights, self.normalizer.member(m)(raw_obs[None]))[0, 0])

    def _track_episodes(self, rewards: np.ndarray, ended: np.ndarray) -> None:
        self._episode_return += rewards
        self._episode_length += 1
        if not ended.any():
            return
        for m, env in zip(*np.nonzero(ended), strict=True):
            self.finished_episodes[m].append(
                (float(self._episode_return[m, env]), int(self._episode_length[m, env]))
            )
        self._episode_return[ended] = 0.0
        self._episode_length[ended] = 0

    # -- learning -----------------------------------------------------------------------------

    def update(self, rollout: Rollout) -> list[dict[str, float]]:
        """The PPO update of every member from its own experience; each member's statistics."""
        config = self.config
        steps, g, n = rollout.rewards.shape
        flat = (steps, g * n)
        advantages, returns = gae_advantages(
            rollout.rewards.reshape(flat),
            rollout.values.reshape(flat),
            rollout.next_values.reshape(flat),
            rollout.terminated.reshape(flat),
            rollout.truncated.reshape(flat),
            config.gamma,
            config.gae_lambda,
            config.peb,
        )
        batch = steps * n

        def per_member(array: np.ndarray) -> torch.Tensor:
            """(steps, members, envs, ...) -> (members, steps * envs, ...), member-major."""
            array = array.reshape(steps, g, n, *array.shape[3:])
            return torch.from_numpy(
                np.ascontiguousarray(np.moveaxis(array, 1, 0).reshape(g, batch, *array.shape[3:]))
            )

        observations = per_member(rollout.observations)
        actions = per_member(rollout.actions)
        actions = actions.long() if self.action.discrete else actions.float()
        old_log_probs = per_member(rollout.log_probs).float()
        advantages_t = per_member(advantages.reshape(steps, g, n)).float()
        returns_t = per_member(returns.reshape(steps, g, n)).float()
        tensors = [observations, actions, old_log_probs, advantages_t, returns_t]
        if config.clip_value_loss:
            tensors.append(per_member(rollout.values.reshape(steps, g, n)).float())

        totals = torch.zeros(4, g)
        size = config.minibatch_size
        members = torch.arange(g)[:, None]
        for epoch in range(config.epochs):
            order = torch.from_numpy(np.stack([rng.permutation(batch) for rng in self.rngs]))
            shuffled = [t[members, order] for t in tensors]
            last_epoch = epoch == config.epochs - 1
            for start in range(0, batch, size):
                minibatch = [t[:, start : start + size] for t in shuffled]
                losses = self.minibatch_step(*minibatch, report=last_epoch)
                if last_epoch:
                    totals += losses * (minibatch[0].shape[1] / batch)  # the last epoch's means
        self.updates += 1
        values = rollout.values.reshape(steps, g, n)
        returns = returns.reshape(steps, g, n)
        stats = []
        for m in range(g):
            explained = 1.0 - np.var(returns[:, m] - values[:, m]) / max(
                np.var(returns[:, m]), 1e-12
            )
            policy_loss, value_loss, entropy, clip_fraction = (float(x) for x in totals[:, m])
            stats.append(
                {
                    "policy_loss": policy_loss,
                    "value_loss": value_loss,
                    "entropy": entropy,
                    "clip_fraction": clip_fraction,
                    "explained_variance": float(explained),
                }
            )
        return stats

    def minibatch_step(
        self, obs, actions, old_log_probs, advantages, returns, old_values=None, report=True
    ) -> torch.Tensor | None:
        """One gradient step of every member on its own minibatch (tensors of shape
        (members, minibatch, ...)); with `report`, each member's (policy loss, value loss,
        entropy, clip fraction), shape (4, members)."""
        losses, total = self.losses(
            obs, actions, old_log_probs, advantages, returns, report, old_values
        )
        for parameter in self._trained:
            parameter.grad = None
        total.backward()
        gradients = [p.grad for p in self._trained]
        # gradient-norm clipping per member: one norm over all of a member's parameters
        # (summed tensor by tensor: a sum over a stacked (tensors, G) matrix would reduce
        # along different axes, in a different order, when G = 1)
        squares = [s.sum(1) for s in torch._foreach_mul(gradients, gradients)]
        norms = functools.reduce(torch.add, squares).sqrt()
        limit = self.config.max_grad_norm
        scale = torch.where(norms > limit, limit / (norms + 1e-6), torch.ones_like(norms))
        torch._foreach_mul_(gradients, [scale[:, None]] * len(gradients))
        self._adam_step(gradients)
        return losses

    def _adam_step(self, gradients: list[torch.Tensor]) -> None:
        """`self.optimizer.step()` as its fused kernel alone (`torch._fused_adam_`, the very
        call `torch.optim.Adam(fused=True)` makes), without the optimiser's per-call Python
        work, about a tenth of an update at G = 10. The members share one step count, so one
        tensor holds it for every parameter."""
        if self._adam is None:
            if not self.optimizer.state:
                self.optimizer.step()  # torch lays out Adam's state on its first step
                self._adam = self._shared_adam_state()
                return
            self._adam = self._shared_adam_state()
        step, exp_avgs, exp_avg_sqs = self._adam
        group = self.optimizer.param_groups[0]
        beta1, beta2 = group["betas"]
        step.add_(1.0)
        torch._fused_adam_(
            self._trained,
            gradients,
            exp_avgs,
            exp_avg_sqs,
            [],
            [step] * len(self._trained),
            amsgrad=False,
            lr=group["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=group["weight_decay"],
            eps=group["eps"],
            maximize=False,
        )

    def _shared_adam_state(self) -> tuple[torch.Tensor, list[torch.Tensor], list[torch.Tensor]]:
        states = [self.optimizer.state[p] for p in self._trained]
        step = torch.tensor(float(states[0]["step"]))
        for state in states:
            state["step"] = step
        return step, [s["exp_avg"] for s in states], [s["exp_avg_sq"] for s in states]

    def losses(
        self, obs, actions, old_log_probs, advantages, returns, report=True, old_values=None
    ):
        """Every member's PPO loss on its minibatch, and their sum (what backward runs on):

        L = -mean(min(r A, clip(r, 1 - eps, 1 + eps) A)) - c_H mean(H) + c_V mean((V - R)^2),
        with r = pi(a|s) / pi_old(a|s) and A normalised within the member's minibatch. With
        `clip_value_loss` (and the rollout's `old_values`), ppo2's value loss:
        mean(max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2)).
        """
        config, model, theta = self.config, self.model, self.parameters
        advantages = (advantages - advantages.mean(1, keepdim=True)) / (
            advantages.std(1, keepdim=True) + 1e-8
        )
        policy_out = model.policy_net.forward(theta, obs)
        value_out = model.value_net.forward(theta, obs)[..., 0]
        if self.action.discrete:
            log_p = torch.log_softmax(policy_out, dim=-1)
            log_prob = log_p.gather(-1, actions[..., None])[..., 0]
            entropy = -(log_p.exp() * log_p).sum(-1)
        else:
            log_std, inverse_std = model.log_std_and_inverse(theta)
            z = (actions - policy_out) * inverse_std[:, None, :]
            log_prob = (-0.5 * z * z - log_std[:, None, :] - 0.5 * LOG_2PI).sum(-1)
            entropy = (log_std + 0.5 * (1.0 + LOG_2PI)).sum(-1, keepdim=True).expand_as(log_prob)
        ratio = torch.exp(log_prob - old_log_probs)
        clipped = torch.clamp(ratio, 1.0 - config.clip_range, 1.0 + config.clip_range)
        policy_loss = -torch.minimum(ratio * advantages, clipped * advantages).mean(1)
        if config.clip_value_loss:
            if old_values is None:
                raise ValueError("clip_value_loss needs the rollout's values")
            moved = torch.clamp(value_out - old_values, -config.clip_range, config.clip_range)
            value_loss = torch.maximum(
                (value_out - returns) ** 2, (old_values + moved - returns) ** 2
            ).mean(1)
        else:
            value_loss = ((value_out - returns) ** 2).mean(1)
        entropy_mean = entropy.mean(1)
        per_member = (
            policy_loss - config.entropy_coef * entropy_mean + config.value_coef * value_loss
        )
        if not report:
            return None, per_member.sum()
        with torch.no_grad():
            clip_fraction = ((ratio - 1.0).abs() > config.clip_range).float().mean(1)
            stats = torch.stack([policy_loss, value_loss, entropy_mean, clip_fraction])
        return stats, per_member.sum()

    def diverged_members(self) -> set[int]:
        """Members whose parameters are no longer finite (a member's NaN stays its own)."""
        finite = functools.reduce(
            torch.logical_and, [torch.isfinite(p.detach()).all(1) for p in self.parameters]
        )
        return {int(m) for m in torch.nonzero(~finite).flatten()}

    def train_iteration(self, total_steps: int | None = None) -> list[dict[str, float]]:
        """One rollout and update; with `anneal_learning_rate`, the rate of this update is
        the configured one times the share of `total_steps` still to go (ppo2's schedule)."""
        if self.config.anneal_learning_rate:
            if total_steps is None:
                raise ValueError("anneal_learning_rate needs the run's total steps")
            left = max(0.0, 1.0 - self.steps / total_steps)
            for group in self.optimizer.param_groups:
                group["lr"] = self.config.learning_rate * left
        return self.update(self.collect_rollout())

    # -- saving -------------------------------------------------------------------------------

    def member_state(self, m: int) -> dict[str, Any]:
        """Everything needed for member m to go on training exactly where it left off: its
        parameter row, and its Adam moments in the same layout."""
        layout = self.model.layout
        moments = {"exp_avg": [], "exp_avg_sq": []}
        step = 0
        for parameter in self.parameters:
            state = self.optimizer.state.get(parameter, {})
            if state:
                step = int(state["step"])
            for key, values in moments.items():
                values.append(state[key] if state else torch.zeros_like(parameter))
        return {
            "architecture": self.model.architecture(),
            "theta": layout.join(self.parameters)[m].clone(),
            "optimizer": {
                "step": step,
                **{key: layout.join(values)[m].clone() for key, values in moments.items()},
            },
            "normalizer": self.normalizer.member_state(m),
            **(
                {"return_statistics": self.return_statistics.member_state(m)}
                if self.return_statistics is not None
                else {}
            ),
            "rng": self.rngs[m].bit_generator.state,
            "steps": self.steps,
            "updates": self.updates,
        }

    def _load_states(self, states: Sequence[dict[str, Any] | None]) -> None:
        """Members go on from `member_state()` (the environments start new episodes). A group
        shares its step count, so every member must come from the same update."""
        if len(states) != self.members:
            raise ValueError(f"{len(states)} states for {self.members} members")
        if all(s is None for s in states):
            return
        counts = {(int(s["steps"]), int(s["updates"])) for s in states if s is not None}
        if len(counts) != 1 or any(s is None for s in states):
            raise ValueError("the members of a group must resume from the same update")
        expected = self.model.architecture()
        for state in states:
            found = state.get("architecture")
            if found is not None and _plain(found) != expected:
                raise ValueError(
                    f"the checkpoint's networks {_plain(found)} are not this config's {expected}"
                )

        def stacked(key: str, part: str | None = None) -> list[torch.Tensor]:
            rows = torch.stack(
                [torch.as_tensor(s[key] if part is None else s[key][part]) for s in states]
            )
            return self.model.layout.split(rows.float())

        with torch.no_grad():
            for parameter, values in zip(self.parameters, stacked("theta"), strict=True):
                parameter.copy_(values)
        step = int(states[0]["optimizer"]["step"])
        if step:
            moments = zip(
                stacked("optimizer", "exp_avg"), stacked("optimizer", "exp_avg_sq"), strict=True
            )
            for parameter, (exp_avg, exp_avg_sq) in zip(self.parameters, moments, strict=True):
                if parameter.numel():
                    self.optimizer.state[parameter] = {
                        "step": torch.tensor(float(step)),
                        "exp_avg": exp_avg,
                        "exp_avg_sq": exp_avg_sq,
                    }
        for m, state in enumerate(states):
            self.normalizer.load_member(
                m, {k: np.asarray(v) for k, v in state["normalizer"].items()}
            )
            self.rngs[m].bit_generator.state = state["rng"]
            if self.return_statistics is not None and "return_statistics" in state:
                self.return_statistics.load_member(
                    m, {k: np.asarray(v) for k, v in state["return_statistics"].items()}
                )
        (self.steps, self.updates) = counts.pop()

    def close(self) -> None:
        self.envs.close()


def _plain(value: Any) -> Any:
    """A checkpoint's recorded architecture as plain Python values (tensors become lists)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, torch.Tensor):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value

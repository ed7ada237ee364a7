"""The actor-critic's parameter layout, and acting with numpy copies of its weights.

Training updates a matrix of parameter rows, one per member of a seed group
(`ActorCritic` gives the layout of a row); acting uses numpy copies of the same weights and of
the observation normaliser: `GroupActor` for a group's rollout, `NumpyActorCritic` for one
policy (evaluations, the dashboard's live scenes, snapshots, checkpoints). No torch call per
environment step, so a policy runs at nearly the environment's own rate, and a snapshot is a
handful of arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from tl_core.agents.networks import ACTIVATION, MLP, RowLayout, numpy_mlp
from tl_core.agents.normalization import RunningNormalizer

LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class ActionSpec:
    """A Box action of `size` dims within [low, high], or a Discrete one of `size` choices."""

    discrete: bool
    size: int
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()

    @classmethod
    def from_space(cls, space) -> ActionSpec:
        if hasattr(space, "n"):
            return cls(True, int(space.n))
        low, high = (
            np.broadcast_to(space.low, space.shape),
            np.broadcast_to(space.high, space.shape),
        )
        return cls(
            False, int(np.prod(space.shape)), tuple(map(float, low)), tuple(map(float, high))
        )


class ActorCritic:
    """The layout of a member's parameter row: a policy network (Gaussian mean or categorical
    logits, plus a state-independent log standard deviation for Box actions) and a separate
    value network (`tl_core.agents.networks`)."""

    def __init__(self, obs_size: int, action: ActionSpec, hidden: tuple[int, ...]) -> None:
        self.obs_size = obs_size
        self.action = action
        self.hidden = tuple(hidden)
        layout = RowLayout()
        self.policy_net = MLP((obs_size, *hidden, action.size), layout)
        self.log_std = layout.allocate(0 if action.discrete else action.size)
        self.value_net = MLP((obs_size, *hidden, 1), layout)
        self.layout = layout
        self.row_size = layout.size

    def initial_row(self, seed: int) -> torch.Tensor:
        """A member's initial parameters, drawn from its own seed."""
        generator = torch.Generator().manual_seed(int(seed))
        row = torch.zeros(self.row_size)
        self.policy_net.initialise(row, generator, output_gain=0.01)
        self.value_net.initialise(row, generator, output_gain=1.0)
        return row

    def numpy_policy(self, row: torch.Tensor, normalizer: RunningNormalizer) -> NumpyActorCritic:
        """One member's parameter row as a policy that acts with numpy."""
        return NumpyActorCritic(
            *self._numpy_arrays(row.detach().numpy()), self.action, normalizer.frozen_copy()
        )

    def _numpy_arrays(self, rows: np.ndarray):
        """float64 copies of the policy and value layers and the log std, from one row or a
        matrix of rows."""
        return (
            self.policy_net.numpy_weights(rows),
            self.value_net.numpy_weights(rows),
            rows[..., self.log_std.row].astype(np.float64),
        )

    def log_std_and_inverse(self, parameters: list[torch.Tensor]):
        """(log std, 1 / std), (G, action size) each; exp runs on the whole padded tensor."""
        padded_log_std = parameters[self.log_std.index]
        size = self.action.size
        return padded_log_std[:, :size], torch.exp(-padded_log_std)[:, :size]

    def architecture(self) -> dict:
        return architecture(self.obs_size, self.action, self.hidden)

    def actor(self, parameters: list[torch.Tensor], normalizers) -> GroupActor:
        """The members' current policies as numpy arrays, for acting in a rollout."""
        rows = self.layout.join(parameters).numpy()
        return GroupActor(*self._numpy_arrays(rows), self.action, normalizers)


def architecture(obs_size: int, action: ActionSpec, hidden: tuple[int, ...]) -> dict:
    """What a checkpoint records of its networks, and checks when it is loaded."""
    return {
        "obs_size": int(obs_size),
        "action_size": int(action.size),
        "discrete": bool(action.discrete),
        "hidden_sizes": [int(h) for h in hidden],
        "activation": ACTIVATION,
    }


class GroupActor:
    """A group's policies as stacked numpy arrays: one batched forward pass per env step.

    Observations are (members, envs, obs) and already normalised; each member samples with
    its own generator. `member(m)` is member m's policy alone, as evaluations and snapshots
    use it.
    """

    def __init__(self, policy_weights, value_weights, log_std, action: ActionSpec, normalizers):
        self.policy_weights = policy_weights
        self.value_weights = value_weights
        self.log_std = log_std
        self.action = action
        self.normalizers = normalizers
        self._std = np.exp(log_std)[:, None, :] if not action.discrete else None

    def value(self, obs: np.ndarray) -> np.ndarray:
        """V of (members, batch, obs) normalised observations, each member's own."""
        return numpy_mlp(self.value_weights, obs)[..., 0]

    def draws(self, rngs: list[np.random.Generator], steps: int, envs: int) -> np.ndarray:
        """Each member's random numbers for a rollout, drawn at once from its own generator
        (the same stream as drawing step by step): Gaussian noise for Box actions, uniforms
        for Discrete ones; (steps, members, envs, action size or 1)."""
        if self.action.discrete:
            return np.stack([rng.random((steps, envs, 1)) for rng in rngs], axis=1)
        shape = (steps, envs, self.action.size)
        return np.stack([rng.standard_normal(shape) for rng in rngs], axis=1)

    def act(self, obs: np.ndarray, draws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sampled actions for (members, envs, obs) with this step's draws, and the network's
        outputs (logits, or the Gaussian means)."""
        out = numpy_mlp(self.policy_weights, obs)
        if self.action.discrete:
            cumulative = np.cumsum(np.exp(log_softmax(out)), axis=-1)
            return np.minimum((cumulative < draws).sum(-1), self.action.size - 1), out
        return out + self._std * draws, out

    def log_probs(self, actions: np.ndarray, outputs: np.ndarray, draws: np.ndarray):
        """log pi(a|s) of a whole rollout's actions, (steps, members, envs): for a Gaussian,
        from the noise that made each action (z = noise exactly)."""
        if self.action.discrete:
            log_p = log_softmax(outputs)
            return np.take_along_axis(log_p, actions[..., None], -1)[..., 0]
        log_std = self.log_std[:, None, :]
        return (-0.5 * draws * draws - log_std - 0.5 * LOG_2PI).sum(-1)

    def member(self, m: int) -> NumpyActorCritic:
        return NumpyActorCritic(
            [(w[m], b[m]) for w, b in self.policy_weights],
            [(w[m], b[m]) for w, b in self.value_weights],
            self.log_std[m].copy(),
            self.action,
            self.normalizers.member(m),
        )


class NumpyActorCritic:
    def __init__(
        self,
        policy_weights: list[tuple[np.ndarray, np.ndarray]],
        value_weights: list[tuple[np.ndarray, np.ndarray]],
        log_std: np.ndarray,
        action: ActionSpec,
        normalizer: RunningNormalizer,
    ) -> None:
        self.policy_weights = policy_weights
        self.value_weights = value_weights
        self.log_std = log_std
        self.action = action
        self.normalizer = normalizer
        self._low = np.asarray(action.low)
        self._high = np.asarray(action.high)

    # -- on normalised observations (the rollout normalises, updating its statistics) ----------

    def policy_output(self, obs: np.ndarray) -> np.ndarray:
        return numpy_mlp(self.policy_weights, obs)

    def value(self, obs: np.ndarray) -> np.ndarray:
        return numpy_mlp(self.value_weights, obs)[..., 0]

    # -- on raw observations (evaluation, live scenes) ----------------------------------------

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        """The evaluation action: the mean (clipped to the bounds) or the most likely choice."""
        out = self.policy_output(self.normalizer(raw_obs))
        if self.action.discrete:
            return out.argmax(-1)
        return np.clip(out, self._low, self._high).astype(np.float32)

    def sample(self, raw_obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """An action drawn from the policy's distribution with `rng`, as in training: the mean
        plus std times Gaussian noise, clipped to the bounds as the rollout's environments clip
        it, or a choice drawn by its probability (`GroupActor.act`, one member)."""
        out = self.policy_output(self.normalizer(raw_obs))
        if self.action.discrete:
            cumulative = np.cumsum(np.exp(log_softmax(out)), axis=-1)
            draw = rng.random((*out.shape[:-1], 1))
            return np.minimum((cumulative < draw).sum(-1), self.action.size - 1)
        drawn = out + np.exp(self.log_std) * rng.standard_normal(out.shape)
        return np.clip(drawn, self._low, self._high).astype(np.float32)

    def value_of(self, raw_obs: np.ndarray) -> np.ndarray:
        return self.value(self.normalizer(raw_obs))

    def probabilities_of(self, raw_obs: np.ndarray) -> np.ndarray:
        """Categorical action probabilities (Discrete actions only)."""
        return np.exp(log_softmax(self.policy_output(self.normalizer(raw_obs))))

    # -- as plain arrays, for snapshots and checkpoints --------------------------------------

    def arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"log_std": self.log_std}
        for name, weights in (("policy", self.policy_weights), ("value", self.value_weights)):
            for i, (w, b) in enumerate(weights):
                out[f"{name}.{i}.weight"] = w
                out[f"{name}.{i}.bias"] = b
        for key, value in self.normalizer.state().items():
            out[f"obs.{key}"] = np.asarray(value)
        out["obs.skip_last"] = np.array(self.normalizer.skip_last)
        out["obs.enabled"] = np.array(self.normalizer.enabled)
        out["action.discrete"] = np.array(self.action.discrete)
        out["action.low"] = np.asarray(self.action.low, dtype=np.float64)
        out["action.high"] = np.asarray(self.action.high, dtype=np.float64)
        out["action.size"] = np.array(self.action.size)
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> NumpyActorCritic:
        def layers(name):
            count = sum(
                1 for key in arrays if key.startswith(f"{name}.") and key.endswith("weight")
            )
            if count == 0:
                raise ValueError(f"no {name} network in the arrays")
            return [
                (np.asarray(arrays[f"{name}.{i}.weight"]), np.asarray(arrays[f"{name}.{i}.bias"]))
                for i in range(count)
            ]

        policy, value = layers("policy"), layers("value")
        action = ActionSpec(
            bool(arrays["action.discrete"]),
            int(arrays["action.size"]),
            tuple(map(float, arrays["action.low"])),
            tuple(map(float, arrays["action.high"])),
        )
        normalizer = RunningNormalizer(
            policy[0][0].shape[0],
            skip_last=bool(arrays["obs.skip_last"]),
            enabled=bool(arrays["obs.enabled"]),
        )
        normalizer.load({k: arrays[f"obs.{k}"] for k in ("mean", "var", "count")})
        return cls(policy, value, np.asarray(arrays["log_std"]), action, normalizer)


def log_softmax(logits: np.ndarray) -> np.ndarray:
    shifted = logits - logits.max(-1, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(-1, keepdims=True))

"""PPO checkpoints: one file with the run's config, its policy, and the state to resume it.

The file records the networks' architecture (input, hidden and output sizes, activation);
loading checks it against the weights it holds, and resuming against the run's config.

The file is written with `torch.save` and read with `torch.load(weights_only=True)`: it holds
tensors, numbers and strings only (the config as JSON), so loading one never runs code from
it. A file is written to a temporary name and renamed, so a checkpoint is whole or absent.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tl_core.agents.policy import NumpyActorCritic, architecture

FORMAT = "tl-ppo-checkpoint-2"
# before seed groups: the same policy arrays, no recorded architecture, and a training state
# of the old PPO; such a file still loads to act and be evaluated, but cannot resume
EARLIER_FORMAT = "tl-ppo-checkpoint-1"


class CheckpointError(ValueError):
    """A checkpoint file that is missing, unreadable or not one of ours."""


def save_checkpoint(
    path: str | Path,
    *,
    config: dict[str, Any],
    agent: str,
    seed: int,
    policy: NumpyActorCritic,
    training_state: dict[str, Any] | None,
    metrics: dict[str, Any],
) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "config": json.dumps(config, default=list),
        "agent": agent,
        "seed": int(seed),
        "architecture": json.dumps(architecture_of(policy)),
        "policy": {k: torch.as_tensor(np.asarray(v)) for k, v in policy.arrays().items()},
        "training_state": _tensors(training_state) if training_state is not None else {},
        "metrics": json.dumps(metrics),
    }
    temporary = path.with_name(path.name + ".tmp")
    torch.save(payload, temporary)
    os.replace(temporary, path)
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint's contents; `policy` is a ready `NumpyActorCritic`."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises many kinds for a damaged file
        first_line = (str(error).strip().splitlines() or [""])[0][:160]
        raise CheckpointError(
            f"{path} is not a readable checkpoint ({type(error).__name__}: {first_line})"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") not in (FORMAT, EARLIER_FORMAT):
        raise CheckpointError(f"{path} is not a {FORMAT} file")
    try:
        arrays = {k: v.numpy() for k, v in payload["policy"].items()}
        policy = NumpyActorCritic.from_arrays(arrays)
        earlier = payload["format"] == EARLIER_FORMAT
        recorded = architecture_of(policy) if earlier else json.loads(payload["architecture"])
        if recorded != architecture_of(policy):
            raise ValueError(
                f"its weights are not the networks it records ({recorded}, found "
                f"{architecture_of(policy)})"
            )
        return {
            "config": json.loads(payload["config"]),
            "agent": payload["agent"],
            "seed": payload["seed"],
            "architecture": recorded,
            "policy": policy,
            "training_state": {} if earlier else payload["training_state"],
            "metrics": json.loads(payload["metrics"]),
        }
    except (KeyError, ValueError, TypeError, AttributeError) as error:
        raise CheckpointError(f"{path} is damaged: {error}") from None


def architecture_of(policy: NumpyActorCritic) -> dict[str, Any]:
    """The architecture a policy's weights have (`tl_core.agents.policy.architecture`)."""
    weights = policy.policy_weights
    hidden = tuple(int(w.shape[-1]) for w, _ in weights[:-1])
    return architecture(int(weights[0][0].shape[0]), policy.action, hidden)


def _tensors(state: dict[str, Any]) -> dict[str, Any]:
    """The training state with numpy arrays as tensors (what weights_only loading accepts)."""
    out: dict[str, Any] = {}
    for key, value in state.items():
        if isinstance(value, dict):
            out[key] = _tensors(value)
        elif isinstance(value, np.ndarray):
            out[key] = torch.as_tensor(value)
        else:
            out[key] = value
    return out

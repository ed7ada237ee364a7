"""Small tanh MLPs for a group of seeds: each member's parameters are one row of a matrix.

A seed group trains G members of one configuration at once. Each parameter (a layer's
weight or bias) is one float32 tensor of shape (G, ...), a member per row, so one batched
product (`torch.baddbmm`) runs a layer for every member, autograd differentiates all of them
in one backward pass, and one `torch.optim.Adam` step updates them all, elementwise, each
member with its own moments.

A member's numbers must not depend on the group it trains in. Two rules keep them apart:

- Every parameter is padded to a multiple of `ALIGN` floats per member. PyTorch's
  vectorised CPU loops handle a tensor's last few elements (fewer than two SIMD vectors) with
  scalar code, whose `exp` and `tanh` can differ from the vector ones in the last bit; padded
  slots keep each member's elements in whole vectors whatever G is, and each member's slices
  at the same memory alignment.
- Every reduction is along a member's own axis (losses, advantage statistics, the gradient
  norm); nothing sums over members except the total loss, whose gradient is exactly each
  member's own.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import torch

ALIGN = 32  # floats: two AVX-512 vectors
ACTIVATION = "tanh"


def padded(n: int) -> int:
    return -(-n // ALIGN) * ALIGN


@dataclass(frozen=True)
class Slot:
    """One parameter of a member: `n` values at `start` of its row, `padded(n)` reserved."""

    index: int  # which of the group's parameter tensors holds it
    start: int
    n: int

    @property
    def row(self) -> slice:
        return slice(self.start, self.start + self.n)


class RowLayout:
    """Hands out aligned slots of a member's parameter row.

    A group holds each slot as its own tensor of shape (G, padded(n)), a leaf for autograd
    and Adam (slicing one big matrix instead would make every backward pass write a zero
    matrix of the whole size per slice); a member's row, the concatenation of its parts of
    every slot, is what checkpoints and snapshots store.
    """

    def __init__(self) -> None:
        self.size = 0
        self.slots: list[Slot] = []

    def allocate(self, n: int) -> Slot:
        slot = Slot(len(self.slots), self.size, n)
        self.slots.append(slot)
        self.size += padded(n)
        return slot

    def split(self, rows: torch.Tensor) -> list[torch.Tensor]:
        """Rows (G, P) as one contiguous (G, padded(n)) tensor per slot."""
        return [
            rows[:, slot.start : slot.start + padded(slot.n)].contiguous() for slot in self.slots
        ]

    def join(self, parameters: list[torch.Tensor]) -> torch.Tensor:
        """The inverse of `split`: (G, P)."""
        return torch.cat([p.detach() for p in parameters], dim=1)


@dataclass(frozen=True)
class Layer:
    weight: Slot
    bias: Slot
    shape: tuple[int, int]  # (inputs, outputs)


class MLP:
    """x -> tanh(x W1 + b1) -> ... -> h Wn + bn (linear output), for every member at once."""

    def __init__(self, sizes: tuple[int, ...], layout: RowLayout) -> None:
        if len(sizes) < 2 or min(sizes) < 1:
            raise ValueError(f"an MLP needs at least an input and an output size, got {sizes}")
        self.sizes = tuple(sizes)
        self.layers = [
            Layer(layout.allocate(n_in * n_out), layout.allocate(n_out), (n_in, n_out))
            for n_in, n_out in itertools.pairwise(sizes)
        ]

    def forward(self, parameters: list[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
        """`parameters` from `RowLayout.split`, `x` (G, batch, inputs) -> (G, batch, outputs)."""
        members = x.shape[0]
        h = x
        last = len(self.layers) - 1
        for index, layer in enumerate(self.layers):
            weight = _values(parameters, layer.weight).view(members, *layer.shape)
            bias = _values(parameters, layer.bias).unsqueeze(1)
            if layer.shape[1] == 1:
                # a product with one output column takes a matrix-vector kernel when G = 1
                # and a matrix-matrix one otherwise, which round differently
                h = (h * weight.transpose(1, 2)).sum(-1, keepdim=True) + bias
            else:
                h = torch.baddbmm(bias, h, weight)
            if index < last:
                h = torch.tanh(h)
        return h

    def initialise(self, row: torch.Tensor, generator: torch.Generator, output_gain: float):
        """Orthogonal weights (gain sqrt(2) inside, `output_gain` at the output), zero biases,
        as in the PPO implementations of the paper's time (OpenAI Baselines)."""
        for index, layer in enumerate(self.layers):
            gain = output_gain if index == len(self.layers) - 1 else math.sqrt(2.0)
            row[layer.weight.row] = _orthogonal(layer.shape, gain, generator).reshape(-1)
            row[layer.bias.row] = 0.0

    def numpy_weights(self, rows: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """float64 copies of the layers from rows: (G, in, out) and (G, out) for a matrix of
        rows, (in, out) and (out,) for one row."""
        lead = rows.shape[:-1]
        return [
            (
                rows[..., layer.weight.row].reshape(*lead, *layer.shape).astype(np.float64),
                rows[..., layer.bias.row].astype(np.float64),
            )
            for layer in self.layers
        ]


def _values(parameters: list[torch.Tensor], slot: Slot) -> torch.Tensor:
    tensor = parameters[slot.index]
    return tensor if tensor.shape[1] == slot.n else tensor[:, : slot.n]


def numpy_mlp(weights: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray) -> np.ndarray:
    """`MLP.forward` on numpy copies of the weights, for acting without torch: one member's
    (in, out) weights on (..., in), or a group's (G, in, out) on (G, batch, in)."""
    h = x
    for index, (weight, bias) in enumerate(weights):
        h = np.matmul(h, weight) + (bias[:, None, :] if weight.ndim == 3 else bias)
        if index < len(weights) - 1:
            h = np.tanh(h)
    return h


def _orthogonal(shape: tuple[int, int], gain: float, generator: torch.Generator) -> torch.Tensor:
    rows, cols = shape
    a = torch.randn(max(rows, cols), min(rows, cols), generator=generator, dtype=torch.float64)
    q, r = torch.linalg.qr(a)
    q = q * torch.sign(torch.diagonal(r))
    if rows < cols:
        q = q.T
    return (gain * q[:rows, :cols]).to(torch.float32)

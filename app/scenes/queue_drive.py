"""One Queue of Cars episode as it is played in the scene: the model sampled step by step, with
the move of each step kept for the animation to interpolate."""

from __future__ import annotations

from typing import Any

import numpy as np

from tl_core.envs.queue_of_cars import CRASHED, DANGEROUS, N_SLOTS, SAFE, queue_of_cars_model


class Drive:
    """One episode as it is played: the agent's slot, the queue, the time left, and the move
    under way (interpolated between steps)."""

    def __init__(self, time_limit: int) -> None:
        self.reset(time_limit, 0)

    def reset(self, time_limit: int, seed_index: int) -> None:
        self.time_limit, self.seed_index = time_limit, seed_index
        self.slot, self.remaining = 0, time_limit
        self.cars = np.arange(1.0, N_SLOTS, dtype=float)  # the queue ahead: slots 1..8
        self.outcome = "start"
        self.action: int | None = None
        self.ended_for = 0
        self.move: dict[str, Any] | None = None

    @property
    def ended(self) -> bool:
        return self.outcome in ("exit", "crash") or self.remaining == 0

    def step(self, p_dangerous: float, rng: np.random.Generator, now: float) -> None:
        """Choose an action with probability `p_dangerous` of overtaking, sample the model."""
        model = queue_of_cars_model()
        action = DANGEROUS if rng.random() < p_dangerous else SAFE
        after = int(rng.choice(model.n_states, p=model.transitions[self.slot, action]))
        cars_before, slot_before = self.cars.copy(), self.slot
        swerve = "none"
        if after == CRASHED:
            self.outcome, swerve = "crash", "crash"
        elif after == self.slot + 1 and action == SAFE:
            self.cars = self.cars + 1.0  # the whole queue creeps forward
            self.outcome = "advanced"
        elif after == self.slot + 1:
            passed = np.isclose(self.cars, self.slot + 1)
            self.cars = np.where(passed, float(self.slot), self.cars)
            self.outcome, swerve = "overtook", "out-in"
        else:
            self.outcome = "waited" if action == SAFE else "blocked"
            swerve = "out-in" if action == DANGEROUS else "none"
        if after != CRASHED:
            self.slot = after
        if self.slot == N_SLOTS:
            self.outcome = "exit"
        self.action = action
        self.remaining -= 1
        self.move = {
            "start": now,
            "from": float(slot_before),
            "to": float(self.slot),
            "swerve": swerve,
            "cars_from": cars_before,
            "cars_to": self.cars.copy(),
        }

    def text(self) -> str:
        head = "time is up" if self.remaining == 0 and self.outcome != "exit" else None
        head = head or f"remaining time {self.remaining}"
        what = {
            "start": "slot 0, 9 slots to the exit",
            "advanced": "safe: the queue moved",
            "waited": "safe: waiting",
            "overtook": "dangerous: overtook",
            "blocked": "dangerous: no gap, back in line",
            "crash": "dangerous: CRASH!",
            "exit": "reached the exit: +1",
        }[self.outcome]
        return f"{head}\n{what}"

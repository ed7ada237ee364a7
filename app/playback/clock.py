"""The one thread that plays every started policy player, each at its own frame rate (`CLOCK`).

One thread rather than one per browser: with 30 browsers, 30 threads contending for the GIL
with the server's event loop (which sends every frame) cost a third of the frames. A frame is
short (a few simulation steps and a pose message), so one thread keeps up.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Ticking(Protocol):
    def tick(self, now: float) -> float | None:
        """Play a frame if one is due; returns when the next one is due (None: not playing,
        or stopped for good)."""
        ...


class PlayerClock:
    """Calls every added player's `tick` when its next frame is due, on one thread."""

    def __init__(self) -> None:
        self._players: list[Ticking] = []
        self._lock = threading.Lock()
        self._frame_lock = threading.Lock()  # held while a frame plays: `remove` waits for it
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None

    def add(self, player: Ticking) -> None:
        with self._lock:
            self._players.append(player)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="player-clock", daemon=True)
                self._thread.start()
        self.wake()

    def remove(self, player: Ticking) -> None:
        with self._lock:
            if player in self._players:
                self._players.remove(player)
        # A frame of this player in progress ends first (bounded, as a frame that waits on
        # the caller would otherwise never end).
        if threading.current_thread() is not self._thread and self._frame_lock.acquire(timeout=2):
            self._frame_lock.release()

    def wake(self) -> None:
        self._wake.set()

    def _run(self) -> None:
        while True:
            self._wake.clear()  # before the round: a wake-up during it is not lost
            with self._lock:
                players = list(self._players)
            due: list[float] = []
            for player in players:
                with self._frame_lock:
                    next_frame = player.tick(time.monotonic())
                if next_frame is not None:
                    due.append(next_frame)
            wait = min(due) - time.monotonic() if due else 0.5
            if wait > 0:
                self._wake.wait(wait)


CLOCK = PlayerClock()

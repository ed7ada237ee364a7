"""The animation loop of a tabular scene: a frame every so often, a step of the episodes on
some of them.

A `Ticker` owns one daemon thread. It waits `frame_seconds`, then, if the scene is shown, calls
`on_frame(now)` and, if a step is due and the episodes are playing, `on_step(now)`, both under
`lock`; then it waits again. The wait comes after the work, so a slow frame delays the next one
instead of piling frames up. A step is due `step_seconds` after the last one (0: on every
frame); a step that could not run (hidden, or paused) runs on the first frame it can.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext

STOP_WAIT_SECONDS = 1.0  # `stop` waits this long at most for a frame under way


def _always() -> bool:
    return True


class Ticker:
    """Calls `on_frame(now)` every `frame_seconds` and `on_step(now)` at most every
    `step_seconds`, with `now` from `time.monotonic()`. Nothing runs while `shown()` is false;
    steps also wait while `playing()` is false."""

    def __init__(
        self,
        frame_seconds: float,
        on_frame: Callable[[float], None] | None = None,
        *,
        step_seconds: float = 0.0,
        on_step: Callable[[float], None] | None = None,
        shown: Callable[[], bool] = _always,
        playing: Callable[[], bool] = _always,
        lock: AbstractContextManager[object] | None = None,
        name: str = "scene-ticker",
    ) -> None:
        self.frame_seconds, self.step_seconds = frame_seconds, step_seconds
        self.on_frame, self.on_step = on_frame, on_step
        self.shown, self.playing = shown, playing
        self._lock = lock if lock is not None else nullcontext()
        self._stopped = threading.Event()
        self._next_step = 0.0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """No frame starts after this; one under way is waited for (briefly: it may wait on
        the caller's lock)."""
        self._stopped.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=STOP_WAIT_SECONDS)

    def _run(self) -> None:
        while not self._stopped.wait(self.frame_seconds):
            if self.shown():
                self._tick(time.monotonic())

    def _tick(self, now: float) -> None:
        with self._lock:
            if self._stopped.is_set():  # stopped while this frame waited for the lock
                return
            if self.on_frame is not None:
                self.on_frame(now)
            if self.on_step is not None and now >= self._next_step and self.playing():
                self._next_step = now + self.step_seconds
                self.on_step(now)

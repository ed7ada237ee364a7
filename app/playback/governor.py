"""The frame-rate governor: when the server falls behind, every scene plays fewer frames a
second, the same fraction for every browser, and the pages say so.

A classroom's frames leave on the server's event loop, one window of messages per browser and
frame. When the loop cannot send them all in time (a hundred browsers on two cores), viser
merges what a browser has queued, and how many frames a browser gets becomes a matter of luck:
one gets 20 a second, another 3. Playing fewer frames keeps every browser on the same rate,
and the loop's spare time for the clicks of a student.

The measure is the larger of two lags. The loop's: how long a callback handed to the loop
from another thread waits before it runs. A loop that keeps up runs it within a few
milliseconds; one that is behind, after a frame's worth of sends or more. And the clock's:
how late the leading players' frames are, for a server busy with other threads (a crowd's
pages being built) starves the players' clock while its loop may still answer at once. Every
`window` seconds the governor takes the median of each: above `slow_lag` it lowers the
rate one step (`STEPS`), below `fast_lag` for `calm_windows` windows in a row it raises it
one step. A raise that has to be taken back at once (within two windows) doubles the calm it
takes to try again, so the rate settles instead of see-sawing between two steps; one that
holds for `HELD_WINDOWS` windows resets it.
"""

from __future__ import annotations

import asyncio
import logging
import statistics
import threading
import time

log = logging.getLogger(__name__)

STEPS = (1.0, 0.8, 0.6, 0.45, 0.3, 0.2)  # fractions of each player's own frame rate
SAMPLE_SECONDS = 0.05
WINDOW_SECONDS = 1.0
SLOW_LAG = 0.025  # seconds: a median above this lowers the rate
FAST_LAG = 0.006  # seconds: medians below this raise it again
CALM_WINDOWS = 3
MAX_CALM_WINDOWS = 48
HELD_WINDOWS = 10  # a raise that lasts this long resets the calm a raise takes


class FrameGovernor:
    """The fraction (`scale`) of their own frame rate at which every player plays."""

    def __init__(
        self,
        *,
        slow_lag: float = SLOW_LAG,
        fast_lag: float = FAST_LAG,
        calm_windows: int = CALM_WINDOWS,
        sample_seconds: float = SAMPLE_SECONDS,
        window_seconds: float = WINDOW_SECONDS,
    ) -> None:
        if not 0 < fast_lag < slow_lag:
            raise ValueError("need 0 < fast_lag < slow_lag")
        self.slow_lag, self.fast_lag = slow_lag, fast_lag
        self.sample_seconds, self.window_seconds = sample_seconds, window_seconds
        self._first_calm = calm_windows
        self._calm_needed = calm_windows
        self._calm = 0
        self._windows_since_raise: int | None = None
        self.level = 0  # index into STEPS
        self.last_lag = 0.0  # the last window's median, seconds
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._late: list[float] = []  # this window's lateness of leading players' frames

    @property
    def scale(self) -> float:
        return STEPS[self.level]

    def observe(self, median_lag: float) -> float:
        """Take one window's median lag (seconds) into account; returns the new scale."""
        self.last_lag = median_lag
        if self._windows_since_raise is not None:
            self._windows_since_raise += 1
            if self._windows_since_raise > HELD_WINDOWS:  # the last raise held
                self._calm_needed, self._windows_since_raise = self._first_calm, None
        if median_lag > self.slow_lag and self.level < len(STEPS) - 1:
            if self._windows_since_raise is not None and self._windows_since_raise <= 2:
                self._calm_needed = min(2 * self._calm_needed, MAX_CALM_WINDOWS)
            self._windows_since_raise = None
            self._change(self.level + 1, median_lag)
            self._calm = 0
        elif median_lag < self.fast_lag and self.level > 0:
            self._calm += 1
            if self._calm >= self._calm_needed:
                self._calm = 0
                self._windows_since_raise = 0
                self._change(self.level - 1, median_lag)
        else:
            self._calm = 0
        return self.scale

    def frame_late(self, seconds: float) -> None:
        """A leading player's frame came `seconds` after it was due (the players' clock
        thread, starved of the interpreter, falls behind while the loop may keep up)."""
        if len(self._late) < 10_000:
            self._late.append(seconds)

    def _change(self, level: int, lag: float) -> None:
        lowered = level > self.level
        self.level = level
        # a lowered rate is the terminal's news (the teacher's too: the pages say it)
        (log.warning if lowered else log.info)(
            "the scenes play at %d%% of their frame rate (the server's loop lags %.0f ms)",
            round(100 * self.scale),
            1000 * lag,
        )

    def note(self, frame_hz: float) -> str:
        """What a page says of it, for a scene of `frame_hz` frames a second ('' at full
        rate)."""
        if self.level == 0:
            return ""
        return (
            f"the server is busy: every browser's scene plays {frame_hz * self.scale:.0f} "
            f"frames a second instead of {frame_hz:.0f}"
        )

    # -- watching a loop ----------------------------------------------------------------------

    def watch(self, loop: asyncio.AbstractEventLoop) -> None:
        """Sample `loop`'s lag on a thread of its own until `stop` (a server's loop: the
        one a later server gives replaces it)."""
        self.stop()
        self._loop = loop
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(loop, self._stop), name="frame-governor", daemon=True
        )
        self._thread.start()

    def stop(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        """Stop watching (only `loop`, if given: another server's loop goes on being
        watched) and play at the full rate again."""
        if loop is not None and loop is not self._loop:
            return
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2)
        self._thread, self._loop, self._late = None, None, []
        self.level, self._calm, self._calm_needed = 0, 0, self._first_calm
        self._windows_since_raise = None

    def _run(self, loop: asyncio.AbstractEventLoop, stop: threading.Event) -> None:
        lags: list[float] = []
        window_start = time.monotonic()
        while not stop.is_set():
            lags.append(self._sample(loop, stop))
            if time.monotonic() - window_start >= self.window_seconds:
                late, self._late = self._late, []
                self.observe(max(statistics.median(lags), statistics.median(late or [0.0])))
                lags.clear()
                window_start = time.monotonic()
            stop.wait(self.sample_seconds)

    def _sample(self, loop: asyncio.AbstractEventLoop, stop: threading.Event) -> float:
        """One lag: the wait of a callback handed to the loop now (a second at most)."""
        ran = threading.Event()
        ran_at: list[float] = []

        def mark() -> None:  # the time is taken on the loop: this thread's own wait is not lag
            ran_at.append(time.monotonic())
            ran.set()

        sent = time.monotonic()
        try:
            loop.call_soon_threadsafe(mark)
        except RuntimeError:  # the loop is closed: the server is stopping
            stop.set()
            return 0.0
        if not ran.wait(1.0):
            return 1.0
        return ran_at[0] - sent


GOVERNOR = FrameGovernor()

"""At most a few calls a second however often they are asked for: how views redraw.

A view is told about new data far more often than a browser can take a redraw (every curve
point, every progress report of every run), and assigning a plotly figure resends it whole.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any


def start_timer(delay: float, function: Callable[[], None]) -> threading.Timer:
    timer = threading.Timer(delay, function)
    timer.daemon = True
    timer.start()
    return timer


class Throttle:
    """Calls `function` at most `hz` times a second however often a call is requested, and
    always once more after the last request, so the newest state is shown.

    Requesting (`request()`, or calling the throttle) never calls `function` on the caller's
    thread: it runs later, from `call_later(delay, function)` (a timer's thread by default;
    it returns something with `cancel()`). `cancel()` drops the call that is waiting, if any.
    `clock` and `call_later` can be injected.
    """

    def __init__(
        self,
        function: Callable[[], None],
        hz: float,
        *,
        clock: Callable[[], float] = time.monotonic,
        call_later: Callable[[float, Callable[[], None]], Any] = start_timer,
    ) -> None:
        self.function, self.interval = function, 1.0 / hz
        self.clock, self.call_later = clock, call_later
        self._lock = threading.Lock()
        self._pending: Any = None
        self._last = -math.inf

    def request(self) -> None:
        with self._lock:
            if self._pending is not None:
                return  # the pending call will see the newest state
            delay = max(0.0, self._last + self.interval - self.clock())
            self._pending = self.call_later(delay, self._run_pending)

    def __call__(self) -> None:
        self.request()

    def _run_pending(self) -> None:
        with self._lock:
            if self._pending is None:
                return  # cancelled
            self._pending = None
            self._last = self.clock()
        self.function()

    def cancel(self) -> None:
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is not None:
            pending.cancel()

"""The frame-rate governor: a loop that falls behind slows every player alike, and the rate
comes back when the loop keeps up again."""

import asyncio
import threading
import time

import pytest

from app.playback import governor as governor_module
from app.playback.governor import HELD_WINDOWS, STEPS, FrameGovernor
from tests.test_view_mujoco import player

SLOW, FAST = 0.025, 0.006
BUSY = "the server is busy"  # what the page says (FrameGovernor.note)


def test_a_slow_window_lowers_the_rate_one_step_and_calm_ones_raise_it():
    governor = FrameGovernor(slow_lag=SLOW, fast_lag=FAST, calm_windows=3)
    assert governor.scale == 1.0 and governor.note(50) == ""
    assert governor.observe(0.040) == STEPS[1]
    assert governor.observe(0.040) == STEPS[2]
    assert governor.observe(0.010) == STEPS[2]  # neither slow nor calm: it stays
    for _ in range(2):
        assert governor.observe(0.002) == STEPS[2]
    assert governor.observe(0.002) == STEPS[1]  # the third calm window in a row
    assert "plays 40 frames a second instead of 50" in governor.note(50)


def test_the_rate_never_falls_below_the_last_step():
    governor = FrameGovernor()
    for _ in range(3 * len(STEPS)):
        governor.observe(0.5)
    assert governor.scale == STEPS[-1] > 0


def test_a_raise_taken_back_at_once_doubles_the_calm_the_next_one_takes():
    governor = FrameGovernor(slow_lag=SLOW, fast_lag=FAST, calm_windows=2)
    governor.observe(0.040)
    governor.observe(0.002), governor.observe(0.002)
    assert governor.level == 0  # two calm windows raise it
    governor.observe(0.040)  # at full rate the loop falls behind again, at once
    assert governor.level == 1
    for _ in range(3):
        governor.observe(0.002)
    assert governor.level == 1  # now it takes 4 calm windows
    governor.observe(0.002)
    assert governor.level == 0
    for _ in range(HELD_WINDOWS + 1):  # this raise holds: the calm needed is 2 again
        governor.observe(0.010)
    governor.observe(0.040)
    governor.observe(0.002), governor.observe(0.002)
    assert governor.level == 0


def test_bad_thresholds_are_refused():
    with pytest.raises(ValueError, match="fast_lag < slow_lag"):
        FrameGovernor(slow_lag=0.01, fast_lag=0.02)


@pytest.fixture
def loop():
    running = asyncio.new_event_loop()
    thread = threading.Thread(target=running.run_forever, daemon=True)
    thread.start()
    yield running
    running.call_soon_threadsafe(running.stop)
    thread.join(timeout=2)
    running.close()


def wait_until(condition, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


def test_a_real_loop_that_falls_behind_slows_the_rate_and_gets_it_back(loop):
    governor = FrameGovernor(calm_windows=2, sample_seconds=0.01, window_seconds=0.2)
    busy = threading.Event()
    busy.set()

    def hog() -> None:  # a loop that sends to too many browsers: 40 ms of work at a time
        if busy.is_set():
            time.sleep(0.04)
            loop.call_soon(hog)

    loop.call_soon_threadsafe(hog)
    governor.watch(loop)
    try:
        assert wait_until(lambda: governor.level >= 2, 5), governor.last_lag
        assert governor.last_lag > SLOW
        busy.clear()
        assert wait_until(lambda: governor.level == 0, 10), governor.last_lag
    finally:
        governor.stop(loop)
    assert governor.level == 0


def test_late_frames_slow_the_rate_while_the_loop_keeps_up(loop):
    """A server busy with other threads starves the players' clock: its frames come late
    although the loop answers at once."""
    governor = FrameGovernor(calm_windows=2, sample_seconds=0.01, window_seconds=0.2)
    governor.watch(loop)
    try:
        deadline = time.monotonic() + 5
        while governor.level < 2 and time.monotonic() < deadline:
            governor.frame_late(0.05)  # each frame 50 ms after it was due
            time.sleep(0.005)
        assert governor.level >= 2
        assert wait_until(lambda: governor.level == 0, 10)  # on time again: back to full
    finally:
        governor.stop(loop)


def test_stopping_another_loop_leaves_the_watched_one_alone(loop):
    governor = FrameGovernor()
    governor.watch(loop)
    try:
        governor.stop(asyncio.new_event_loop())
        assert governor._thread is not None and governor._thread.is_alive()
    finally:
        governor.stop()
    assert governor._thread is None


def test_every_player_plays_the_governed_share_of_its_own_rate(monkeypatch):
    governor = FrameGovernor()
    monkeypatch.setattr(governor_module, "GOVERNOR", governor)
    monkeypatch.setattr("app.playback.player.GOVERNOR", governor)
    playing = player(frame_hz=50.0)
    playing.set_playing(True)
    now = time.monotonic()
    # absolute tolerances: a relative one scales with the machine's uptime (time.monotonic)
    assert playing.tick(now) == pytest.approx(now + 0.02, abs=1e-9)
    governor.observe(1.0), governor.observe(1.0)  # two steps down
    later = now + 0.02
    assert playing.tick(later) == pytest.approx(later + 0.02 / STEPS[2], abs=1e-9)
    playing.close()


def test_a_page_says_when_the_server_lowers_the_rate_and_frames_keep_coming(tmp_path):
    """A real dashboard in this process, a protocol client on the photo finish: when the
    governor lowers the rate, the page's playing note says so, and the scene still moves."""
    from app.playback.governor import GOVERNOR
    from app.server import Dashboard
    from tests.dashboard_support import free_port
    from tests.viser_client import ProtocolClient, run_coroutine, said_at

    board = Dashboard(port=free_port(), store=str(tmp_path / "runs.sqlite"))

    async def scenario() -> tuple[list[float], int, int]:
        client = ProtocolClient(
            board.url, watch="/views/photo-finish", listen_for=BUSY, listen_in="*playing:*"
        )
        await client.connect()
        await client.wait_for_gui("View", 60)
        await client.set("View", "Hopper photo finish (Fig. 5)")
        while not client.watched and not client.closed:
            await client.receive(0.5)
        GOVERNOR.observe(1.0), GOVERNOR.observe(1.0)  # as a loop that lags a second would
        lowered = len(client.watched)
        deadline = time.monotonic() + 10
        while not said_at(client.heard, time.monotonic()) and time.monotonic() < deadline:
            await client.receive(0.2)
        said = said_at(client.heard, time.monotonic())
        await client.receive(1.0)
        moved = len(client.watched) - lowered
        await client.close()
        return said, moved, GOVERNOR.level

    try:
        said, moved, level = run_coroutine(scenario(), timeout=120)
    finally:
        board.stop()
    assert said, "the page never said the server is busy"
    assert moved > 0 and level > 0
    assert GOVERNOR.level == 0  # a stopped server leaves the full rate behind

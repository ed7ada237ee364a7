"""The MuJoCo views: the policy player on its own, then the five views in a real browser.

The views start no PPO run when they open: they play what the store holds (the shipped
campaign's and static/'s policies), and Walker2d, for which nothing is shipped, stands still.
"""

import os
import re
import time

import numpy as np
import pytest

from app.mujoco_viser import MujocoScene
from app.playback.player import PolicyPlayer
from app.playback.playing_copy import untrained_policy
from app.views import view_title
from app.views.inverted_pendulum import padded, perfect_return
from tests.dashboard_support import canvas_image, changed_fraction, choose_view, save_page
from tests.test_mujoco_viser import FakeScene

# shipped; Walker2d, the PEB hopper's view on another body, plays in test_dashboard_projector
MUJOCO_VIEWS = ("photo-finish", "peb-hopper", "cube-pusher", "inverted-pendulum")
PLAYING = re.compile(r"policy after")

# -- the player, without a browser ---------------------------------------------------------------


def player(env_id="Hopper-v5", copies=(("Standard", False),), time_limit=1000, **kwargs):
    playing = PolicyPlayer(env_id, copies, time_limit, **kwargs)
    playing.attach(
        [
            MujocoScene(FakeScene(), copy.model, f"/t{copy.index}", include_static=False)
            for copy in playing.copies
        ]
    )
    return playing


def shifted_snapshot(copy, shift: float) -> dict:
    """A policy that differs from the untrained one: its action means shifted by `shift`."""
    arrays = dict(untrained_policy(copy.obs_size, copy.action, copy.hidden).arrays())
    last = max(int(key.split(".")[1]) for key in arrays if key.startswith("policy."))
    arrays[f"policy.{last}.bias"] = arrays[f"policy.{last}.bias"] + shift
    return arrays


def test_simulated_time_runs_at_real_time_times_the_speed():
    playing = player(speed=0.5)
    steps = []
    playing.on_step = lambda copy, *rest: steps.append(copy.step)
    for _ in range(50):
        playing.frame(0.02)  # one second of real time at 50 frames a second
    expected = 1.0 * 0.5 / playing.dt  # 62.5 steps of 0.008 s
    assert abs(len(steps) - expected) <= 1
    assert playing.frames == 50


def test_a_time_aware_copy_sees_the_remaining_time():
    playing = player(copies=(("TA", True), ("Standard", False)), time_limit=300)
    ta, standard = playing.copies
    assert ta.obs_size == standard.obs_size + 1 == 12
    assert ta.obs[-1] == pytest.approx(1.0)  # +1 at the reset
    playing.advance(10 * playing.dt)
    assert ta.obs[-1] < 1.0


def test_episodes_restart_when_the_task_or_the_time_limit_ends_them():
    playing = player(time_limit=30)
    ends = []
    playing.on_episode_end = lambda copy: ends.append(copy.last_end)
    copy = playing.copies[0]
    for _ in range(200):
        playing.advance(0.05)
    assert copy.episodes >= 3 and len(ends) == copy.episodes - 1
    for end in ends:
        assert end.steps <= 30
        assert end.terminated or end.steps == 30  # a fall, or the limit (a truncation)
    assert copy.step < 30


def test_a_finished_copy_holds_its_final_pose_then_restarts():
    playing = player(time_limit=5, restart_delay=0.5)
    copy = playing.copies[0]
    playing.advance(6 * playing.dt)
    assert copy.finished and copy.episodes == 1 and copy.step == 5
    final = copy.data.qpos.copy()
    playing.set_speed(0.0)  # hold the clock of the simulation, not of the restart delay
    playing.advance(0.2)
    assert copy.finished and np.array_equal(copy.data.qpos, final)
    playing.advance(0.4)
    assert copy.episodes == 2 and not copy.finished and copy.step == 0


def test_a_fallen_copy_keeps_falling_with_its_motors_off_until_it_restarts():
    playing = player(time_limit=1000, restart_delay=0.5)
    copy = playing.copies[0]
    steps = []
    playing.on_step = lambda copy, *rest: steps.append(copy.step)
    while not copy.finished:  # an untrained hopper falls over
        playing.advance(playing.dt)
    assert copy.falling and copy.last_end.terminated
    fell_at, height = copy.step, copy.data.qpos[1]
    playing.advance(0.2)
    assert copy.finished and copy.step == fell_at and len(steps) == fell_at  # no more steps
    assert copy.data.qpos[1] < height and not np.any(copy.data.ctrl)
    playing.advance(0.4)
    assert copy.episodes == 2 and copy.step < fell_at


def test_synchronised_copies_start_their_episodes_together():
    playing = player(copies=(("TA", True), ("Standard", False)), time_limit=5, sync_restarts=True)
    ta, standard = playing.copies
    playing.advance(3 * playing.dt)
    ta.finished = True  # as if TA had fallen: it waits for the standard copy
    playing.advance(4 * playing.dt)
    assert ta.episodes == standard.episodes == 2


def test_a_new_snapshot_takes_over_at_once_in_a_fresh_episode():
    playing = player(time_limit=1000)
    copy = playing.copies[0]
    assert copy.untrained
    snapshot = shifted_snapshot(copy, 0.5)
    before = copy.policy
    playing.advance(5 * playing.dt)
    assert copy.step == 5 and copy.episodes == 1
    assert playing.set_policy("Standard", snapshot, step=20_480)
    assert not playing.set_policy("Standard", snapshot, step=20_480)  # the same one again
    playing.advance(playing.dt)  # mid-episode: it does not wait for the 1000-step end
    assert copy.episodes == 2 and copy.step == 1
    assert copy.policy is not before and copy.policy_step == 20_480 and not copy.untrained
    np.testing.assert_allclose(copy.policy.act(np.zeros(11)), before.act(np.zeros(11)) + 0.5)
    assert playing.set_policy("Standard", None)  # the run has no snapshot: untrained again
    playing.advance(playing.dt)
    assert copy.untrained and copy.episodes == 3


def test_synchronised_copies_restart_together_when_one_gets_a_snapshot():
    playing = player(copies=(("TA", True), ("Standard", False)), time_limit=300, sync_restarts=True)
    ta, standard = playing.copies
    playing.advance(10 * playing.dt)
    playing.set_policy("TA", shifted_snapshot(ta, 0.1), step=1)
    playing.advance(playing.dt)
    assert ta.episodes == standard.episodes == 2 and ta.step == standard.step == 1


def test_a_held_copy_without_a_policy_stands_still_while_the_others_play():
    playing = player(
        copies=(("TA", True), ("Standard", False)), time_limit=300, hold_untrained=True
    )
    ta, standard = playing.copies
    playing.set_policy("TA", shifted_snapshot(ta, 0.0), step=1)
    start = standard.data.qpos.copy()
    playing.advance(20 * playing.dt)
    assert ta.step > 0 and standard.step == 0
    np.testing.assert_array_equal(standard.data.qpos, start)


def test_a_snapshot_of_another_environment_is_refused():
    playing = player(time_limit=20)
    other = player(env_id="InvertedPendulum-v5").copies[0]
    with pytest.raises(ValueError, match="inputs"):
        playing.set_policy("Standard", shifted_snapshot(other, 0.0))


def test_every_frame_poses_every_copy_and_interpolates_between_steps():
    playing = player(copies=(("TA", True), ("Standard", False)), time_limit=300)
    playing.frame(0.02)
    for scene in playing.scenes:
        sent = [key for key, _ in scene.groups[0].handle.assigned]
        assert sent.count("batched_positions") == 1 and sent.count("batched_wxyzs") == 1
    copy = playing.copies[0]
    drawn = playing.drawn_states()[0].qpos
    low = np.minimum(copy.previous_qpos, copy.data.qpos) - 1e-12
    high = np.maximum(copy.previous_qpos, copy.data.qpos) + 1e-12
    assert np.all((low <= drawn) & (drawn <= high))


def test_the_last_second_is_replayed_slowly_and_ends_on_the_final_pose():
    playing = player(time_limit=200, keep_seconds=1.0, restart_delay=10.0)
    copy = playing.copies[0]
    assert not playing.replay_last()
    while not copy.finished:
        playing.advance(0.05)
    assert len(copy.last_tail) == min(copy.last_end.steps + 1, 126)
    final = copy.last_tail[-1]
    assert final.step == copy.last_end.steps  # the clip ends on the episode's last state
    assert playing.replay_last(seconds=1.0, speed=0.25)
    length = min(125, len(copy.last_tail) - 1)
    frames = 0
    while playing.replaying:
        playing.frame(0.02)
        frames += 1
    assert abs(frames - length * playing.dt / 0.25 / 0.02) <= 2  # four times slower
    playing.replaying = True  # the last frame of the clip: the final pose
    playing._replay_cursor = length
    np.testing.assert_allclose(playing.drawn_states()[0].qpos, final.qpos)
    assert copy.shown_step == final.step


def test_the_thread_plays_only_while_playing():
    playing = player()
    playing.start()
    try:
        time.sleep(0.3)
        assert playing.frames == 0
        playing.set_playing(True)
        deadline = time.monotonic() + 10
        while playing.frames < 5 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert playing.frames >= 5
    finally:
        playing.close()


def test_a_perfect_balancers_return_decays_with_the_remaining_time():
    values = perfect_return(1000, 0.99)
    assert values[0] == pytest.approx((1 - 0.99**1000) / 0.01)
    assert values[-1] == 0.0 and np.all(np.diff(values) < 0)
    assert values[999] == pytest.approx(1.0)  # one step left: one reward
    np.testing.assert_array_equal(perfect_return(4, 1.0), [4, 3, 2, 1, 0])
    column = padded([1.0, 2.0], 4)
    assert column[:2].tolist() == [1.0, 2.0] and np.isnan(column[2:]).all()


# -- the views in a real browser -----------------------------------------------------------------


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of one process (not its children: the training workers)."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wait_until_playing(page) -> None:
    page.get_by_text(PLAYING).first.wait_for(timeout=60_000)


def test_a_hopper_scene_delivers_20_pose_updates_per_second(server, browser):
    page = browser.new_page(viewport={"width": 1400, "height": 850})
    received: list[float] = []
    page.on(
        "websocket",
        lambda ws: ws.on("framereceived", lambda _payload: received.append(time.monotonic())),
    )
    page.goto(server.url)
    page.get_by_role("combobox", name="View").wait_for(timeout=30_000)
    choose_view(page, view_title("photo-finish"))
    wait_until_playing(page)
    page.wait_for_timeout(3000)  # past the training workers' start-up
    cpu_before, start = cpu_seconds(server.process.pid), time.monotonic()
    page.wait_for_timeout(4000)
    end, cpu_after = time.monotonic(), cpu_seconds(server.process.pid)
    frames = sum(start <= t < end for t in received)
    rate = frames / (end - start)
    share = (cpu_after - cpu_before) / (end - start)
    print(f"\nphoto-finish: {rate:.1f} websocket frames/s, server process {share:.0%} of a core")
    assert rate >= 20, rate
    page.close()


@pytest.mark.parametrize("view_id", MUJOCO_VIEWS)
def test_each_mujoco_view_plays_its_scene(server, browser, view_id):
    page = browser.new_page(viewport={"width": 1400, "height": 850})
    page.goto(server.url)
    page.get_by_role("combobox", name="View").wait_for(timeout=30_000)
    choose_view(page, view_title(view_id))
    wait_until_playing(page)
    page.wait_for_timeout(2000)
    first = canvas_image(page, view_id)
    if view_id == "inverted-pendulum":
        save_page(page, f"{view_id}-page")
    changes = []
    for _ in range(3):  # a copy may hold a final pose for a moment: try a few pairs
        page.wait_for_timeout(1000)
        second = canvas_image(page)
        changes.append(changed_fraction(first, second))
        if changes[-1] > 0.001:
            break
        first = second
    assert changes[-1] > 0.001, changes
    page.close()


def test_players_of_the_same_scene_share_one_simulation():
    leader = player(copies=(("TA", True), ("Standard", False)), time_limit=300, seed=7)
    mirror = player(copies=(("TA", True), ("Standard", False)), time_limit=300, seed=7)
    other = player(copies=(("TA", True), ("Standard", False)), time_limit=300, seed=7, speed=0.5)
    steps = {"leader": 0, "mirror": 0}
    leader.on_step = lambda *args: steps.__setitem__("leader", steps["leader"] + 1)
    mirror.on_step = lambda *args: steps.__setitem__("mirror", steps["mirror"] + 1)
    starts = []
    mirror.on_episode_start = lambda copy: starts.append(copy.index)
    try:
        for p in (leader, mirror, other):
            p.set_playing(True)
        for _ in range(40):
            leader.frame(0.02)
            mirror.frame(0.02)
            other.frame(0.02)
        assert mirror.following is leader and leader.following is None
        assert other.following is None  # another speed: its own simulation
        for mine, theirs in zip(mirror.copies, leader.copies, strict=True):
            np.testing.assert_array_equal(mine.data.qpos, theirs.data.qpos)
            assert mine.step == theirs.step > 0
        assert steps["mirror"] == steps["leader"] > 0  # its hooks saw every step
        assert sorted(starts) == [0, 1]  # joining counts as the start of an episode
        leader.close()
        for _ in range(5):
            mirror.frame(0.02)
        assert mirror.following is None  # it took over, with fresh episodes
        assert all(copy.step > 0 for copy in mirror.copies)
    finally:
        for p in (leader, mirror, other):
            p.close()


def test_the_photo_finish_plays_the_campaigns_typical_seeds_and_says_which(server, browser):
    """Opened, the view plays the committed campaign's agents at once: for each agent the seed
    nearest the median of Fig. 5's measure, named in its lane and in the panel."""
    from app.views.photo_finish import PhotoFinishView
    from tl_core.campaign.demos import demo_variant

    demo = demo_variant(*PhotoFinishView.campaign)
    assert demo is not None  # static/campaign has Fig. 5
    page = browser.new_page(viewport={"width": 1400, "height": 850})
    page.goto(server.url)
    page.get_by_role("combobox", name="View").wait_for(timeout=30_000)
    choose_view(page, view_title("photo-finish"))
    for agent, label in (("ta", "TA"), ("standard", "Standard")):
        seed = demo.demos[agent].seed
        page.get_by_text(re.compile(rf"{label} \(seed {seed}\): policy after")).first.wait_for(
            timeout=60_000
        )
    text = page.locator("body").inner_text()
    assert "Playing the campaign's agents" in text
    assert f"seed {demo.demos['ta'].seed}, the typical one of 10" in text
    assert "untrained policy" not in text
    page.close()

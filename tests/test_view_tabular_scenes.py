"""The Last Moment and Queue of Cars views: what they compute, checked against the exact
solutions, and the views themselves in a real browser."""

import re

import numpy as np

from app.scenes.last_moment_episode import Episode, episode_text, greedy_action
from app.scenes.queue_drive import Drive
from tests.dashboard_support import (
    canvas_image,
    changed_fraction,
    choose_view,
    open_dashboard,
    save_page,
)
from tl_core import exact
from tl_core.analysis.last_moment import exact_p_jump, learned_p_jump
from tl_core.analysis.queue_of_cars import (
    optimum_p_dangerous,
    snapshot_p_dangerous,
    table_p_dangerous,
)
from tl_core.envs.last_moment import JUMP, STATE_A, STATE_B, STAY, last_moment_model
from tl_core.envs.queue_of_cars import N_SLOTS, queue_of_cars_model
from tl_core.time_limits import PEB, STANDARD, TIME_AWARE, remaining_time_feature

# -- the Last Moment problem -------------------------------------------------------------------


def test_a_ta_table_equal_to_backward_induction_jumps_only_at_the_last_step():
    table = exact.backward_induction(last_moment_model(), 3, 1.0)
    np.testing.assert_array_equal(learned_p_jump([table], True, 3), [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(exact_p_jump(TIME_AWARE, 3, 1.0), [1.0, 0.0, 0.0])
    for limit in range(1, 9):
        expected = np.zeros(limit)
        expected[0] = 1.0
        np.testing.assert_array_equal(exact_p_jump(TIME_AWARE, limit, 1.0), expected)


def test_the_exact_time_unaware_answer_is_one_half_at_t2_and_never_beyond():
    np.testing.assert_allclose(exact_p_jump(STANDARD, 2, 1.0), [0.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(exact_p_jump(STANDARD, 1, 1.0), [1.0])
    for limit in range(3, 9):
        np.testing.assert_allclose(exact_p_jump(STANDARD, limit, 1.0), np.zeros(limit))
    # the time-unlimited optimum (PEB's target) never jumps into the trap
    np.testing.assert_array_equal(exact_p_jump(PEB, 4, 0.99), np.zeros(4))


def test_learned_p_jump_averages_each_seeds_greedy_choice():
    model, limit = last_moment_model(), 4
    optimum = exact.backward_induction(model, limit, 1.0)
    always_jump = optimum.copy()
    always_jump[1:, STATE_A, JUMP] = optimum[1:, STATE_A, STAY] + 1.0
    np.testing.assert_array_equal(
        learned_p_jump([optimum, always_jump], True, limit), [1.0, 0.5, 0.5, 0.5]
    )
    stays, jumps = np.zeros((2, 2)), np.zeros((2, 2))
    stays[STATE_A] = [0.3, 0.1]
    jumps[STATE_A] = [0.1, 0.3]
    # time-unaware: one choice for every remaining time
    np.testing.assert_array_equal(learned_p_jump([stays, jumps, jumps], False, 3), [2 / 3] * 3)


def test_the_greedy_ta_episode_stays_then_jumps_at_the_last_step():
    limit = 5
    table = exact.backward_induction(last_moment_model(), limit, 1.0)
    state, rewards = STATE_A, []
    for remaining in range(limit, 0, -1):
        action = greedy_action(table, True, state, remaining)
        if state == STATE_A and action == JUMP:
            state, reward = STATE_B, 1.0
        else:
            reward = 0.0 if state == STATE_A else -1.0
        rewards.append(reward)
    assert rewards == [0.0, 0.0, 0.0, 0.0, 1.0]
    assert greedy_action(np.array([[0.0, 1.0], [0.0, 0.0]]), False, STATE_A, 3) == JUMP


def test_the_text_above_the_agent_gives_the_time_left_and_the_return():
    episode = Episode(3)
    assert episode_text(episode).startswith("remaining time 3")
    episode.remaining, episode.last_reward, episode.total = 0, 1.0, 1.0
    assert episode_text(episode) == "time is up\njumped: +1 · return +1"


# -- the Queue of Cars -------------------------------------------------------------------------


def test_the_optimum_changes_with_the_remaining_time_in_every_slot():
    p, hopeless = optimum_p_dangerous(15, 0.99)
    assert p.shape == (15, N_SLOTS)
    for slot in range(N_SLOTS):
        reachable = p[~hopeless[:, slot], slot]
        assert set(reachable) == {0.0, 1.0}, slot  # safe with time to spare, then dangerous
        taus = np.arange(1, 16)[~hopeless[:, slot]]
        dangerous_at = taus[reachable == 1.0]
        assert dangerous_at.max() < taus[reachable == 0.0].min()
    # one slot from the exit, with one step left: overtake; with time to spare: wait
    assert p[0, N_SLOTS - 1] == 1.0 and p[14, N_SLOTS - 1] == 0.0


def test_hopeless_cells_are_those_where_the_exit_is_out_of_reach():
    _, hopeless = optimum_p_dangerous(15, 0.99)
    taus = np.arange(1, 16)[:, None]
    slots_to_go = N_SLOTS - np.arange(N_SLOTS)[None, :]
    np.testing.assert_array_equal(hopeless, taus < slots_to_go)


def test_a_ta_table_equal_to_backward_induction_gives_the_optimum():
    table = exact.backward_induction(queue_of_cars_model(), 15, 0.99)
    p, _ = optimum_p_dangerous(15, 0.99)
    np.testing.assert_array_equal(table_p_dangerous(table, True, 15), p)
    np.testing.assert_array_equal(snapshot_p_dangerous({"q": table}, True, 15), p)


def test_a_time_unaware_table_gives_one_choice_for_every_remaining_time():
    table = np.zeros((N_SLOTS + 2, 2))
    table[:N_SLOTS:2, 1] = 1.0  # dangerous in the even slots
    p = table_p_dangerous(table, False, 15)
    assert p.shape == (15, N_SLOTS)
    np.testing.assert_array_equal(p, np.tile(np.arange(N_SLOTS) % 2 == 0, (15, 1)))


def test_a_ppo_snapshot_gives_its_policys_probabilities_per_remaining_time():
    from tl_core.agents.normalization import RunningNormalizer
    from tl_core.agents.policy import ActionSpec, NumpyActorCritic

    n_obs, limit = N_SLOTS + 2 + 1, 15  # one-hot slots and the remaining-time feature
    weight = np.zeros((n_obs, 2))
    weight[-1, 1] = -3.0  # overtake more as the time runs out
    policy = NumpyActorCritic(
        [(weight, np.zeros(2))],
        [(np.zeros((n_obs, 1)), np.zeros(1))],
        np.zeros(0),
        ActionSpec(True, 2),
        RunningNormalizer(n_obs, enabled=False),
    )
    p = snapshot_p_dangerous(policy.arrays(), True, limit)
    feature = remaining_time_feature(limit - np.arange(1, limit + 1), limit)
    expected = 1.0 / (1.0 + np.exp(3.0 * feature))
    np.testing.assert_allclose(p, np.tile(expected[:, None], (1, N_SLOTS)), rtol=1e-5)


def test_a_played_episode_follows_the_models_probabilities():
    rng = np.random.default_rng(0)
    outcomes: dict[str, int] = {}
    for _ in range(3000):
        drive = Drive(15)
        drive.step(1.0, rng, 0.0)
        outcomes[drive.outcome] = outcomes.get(drive.outcome, 0) + 1
        if drive.outcome == "overtook":  # the passed car is now behind the agent
            assert drive.slot == 1 and 0.0 in drive.cars and 1.0 not in drive.cars
    assert abs(outcomes["overtook"] / 3000 - 0.8) < 0.03
    assert abs(outcomes["crash"] / 3000 - 0.1) < 0.02
    drive = Drive(15)
    while drive.outcome != "advanced":
        drive.step(0.0, rng, 0.0)
    np.testing.assert_array_equal(drive.cars, np.arange(2.0, N_SLOTS + 1))  # the queue moved


# -- in a browser ------------------------------------------------------------------------------

ALL_DONE = re.compile(r"(\d+) runs: \1 done")


def wait_until_all_done(page, timeout: float = 240.0) -> None:
    """Wait until the shown view's status says every one of its runs is done."""
    page.get_by_text(ALL_DONE).locator("visible=true").first.wait_for(timeout=timeout * 1000)


def show_the_plot(page, title: str) -> None:
    """Scroll the control panel down to a plot, by its title (drawn by plotly)."""
    plot_title = page.get_by_text(title).first
    plot_title.evaluate("e => (e.closest('.js-plotly-plot') || e).scrollIntoView({block: 'end'})")
    page.wait_for_timeout(300)
    assert plot_title.is_visible()


def assert_the_scene_animates(page, name: str) -> None:
    """Two pictures of the scene ~1.5 s apart differ: its agents or its labels moved (a
    still scene renders the very same pixels; a starved software renderer gets more tries)."""
    before = canvas_image(page, name)
    changes = []
    for _ in range(6):
        page.wait_for_timeout(1500)
        now = canvas_image(page)
        changes.append(changed_fraction(before, now))
        if changes[-1] > 0.0003:
            return
        before = now
    raise AssertionError(f"the scene did not change: changed fractions {changes}")


def test_last_moment_view_plays_episodes_and_plots_p_jump(server, browser):
    page = open_dashboard(browser, server.url)
    choose_view(page, "The Last Moment problem")
    wait_until_all_done(page)
    page.wait_for_timeout(2000)
    assert_the_scene_animates(page, "last-moment")
    show_the_plot(page, "P(jump in A) by remaining time")
    save_page(page, "last-moment-page")
    page.close()


def test_queue_of_cars_view_plays_episodes_and_ppo_plays_the_shipped_runs(server, browser):
    page = open_dashboard(browser, server.url)
    choose_view(page, "Queue of Cars (Fig. 2)")
    wait_until_all_done(page)
    page.wait_for_timeout(2000)
    assert_the_scene_animates(page, "queue-of-cars")
    show_the_plot(page, "P(dangerous): learned by Q-learning, and the optimum")
    save_page(page, "queue-of-cars-page")
    page.get_by_role("combobox", name="Learner").click()
    page.get_by_role("option", name="PPO (Fig. 2)", exact=True).click()
    # choosing PPO starts no training: the campaign's shipped PPO runs are shown
    page.get_by_text(re.compile(r"runs: \d+ done \(\d+ from the store\)")).locator(
        "visible=true"
    ).first.wait_for(timeout=30_000)
    show_the_plot(page, "P(dangerous): learned by PPO, and the optimum")
    assert not page.get_by_text(re.compile(r"\d+ (running|queued)")).locator("visible=true").count()
    page.close()

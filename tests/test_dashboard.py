"""The dashboard in a real browser: a real `tl serve`, Debian's headless Chromium."""

import time

from tests.dashboard_support import (
    canvas_image,
    changed_fraction,
    open_dashboard,
    save_page,
    wait_until_status,
)


def test_serve_binds_localhost_and_the_page_loads(server, browser):
    # how fast it starts is measured by bench/serve_startup.py
    assert server.url.startswith("http://127.0.0.1:")
    page = open_dashboard(browser, server.url)
    assert page.get_by_text("Time limits in RL").first.is_visible()
    save_page(page, "page")
    page.close()


def test_two_goal_view_renders_and_ta_changes_what_it_shows(server, browser):
    page = open_dashboard(browser, server.url)
    wait_until_status(page, "done")
    page.wait_for_timeout(1500)
    canvas_image(page, "two-goal-compare")
    page.get_by_label("Compare").click()  # one grid: the agent the checkboxes define
    page.get_by_label("Play episodes").click()  # hold the agent still, to compare pictures
    wait_until_status(page, "3 runs")
    page.wait_for_timeout(1500)
    standard = canvas_image(page, "two-goal-standard")
    page.get_by_label("Time-aware (TA)").click()
    page.wait_for_timeout(2500)
    time_aware = canvas_image(page, "two-goal-ta")
    assert changed_fraction(standard, time_aware) > 0.01
    page.close()


def test_two_browsers_keep_independent_toggles(server, browser):
    first = open_dashboard(browser, server.url, scene=False)
    second = open_dashboard(browser, server.url, scene=False)
    first.get_by_label("Compare").click()
    first.get_by_label("Time-aware (TA)").click()
    time.sleep(1.0)
    assert first.get_by_label("Time-aware (TA)").is_checked()
    assert not first.get_by_label("Compare").is_checked()
    assert not second.get_by_label("Time-aware (TA)").is_checked()
    assert second.get_by_label("Compare").is_checked()
    first.close()
    second.close()

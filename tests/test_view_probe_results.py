"""The probe results page: the shipped rows in a real `tl serve` and headless Chromium, and a
`tl probe` run into the server's store appearing after Refresh."""

import json
import subprocess
import sys

import pytest

from app.views import view_title
from app.views.probe_results import SHIPPED_RESULTS, newest_per_setting, table_html
from tests.dashboard_support import ServeProcess, choose_view, open_dashboard, save_page

TITLE = view_title("probe-results")
NEW_TARGET = "tl:q-ta+peb"  # not among the shipped rows


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    store = tmp_path_factory.mktemp("probe-view") / "runs.sqlite"
    serve = ServeProcess(store, workers=1)
    yield serve, store
    serve.stop()


def dismiss_notifications(page) -> None:
    """Close the browser's notices (headless Chromium's software-WebGL one) before a
    screenshot: they cover the table's corner."""
    for button in page.locator(".mantine-Notification-closeButton").all():
        button.click()
    page.wait_for_timeout(300)


def shipped_targets() -> list[str]:
    return [result["target"] for result in json.loads(SHIPPED_RESULTS.read_text())]


def test_the_shipped_table_holds_our_agents_sb3s_and_the_examples_with_their_verdicts():
    shipped = json.loads(SHIPPED_RESULTS.read_text())
    no_timeouts = {"replay_buffer_kwargs": {"handle_timeout_termination": False}}

    def handles_timeouts(result) -> bool:
        buffer = result["settings"].get("replay_buffer_kwargs") or {}
        return buffer.get("handle_timeout_termination", True)

    verdicts = {
        (result["target"], handles_timeouts(result)): (
            result["bootstraps_at_truncation"],
            result["time_aware"],
        )
        for result in shipped
    }
    assert verdicts == {
        ("tl:q-standard", True): (False, False),
        ("tl:q-ta", True): (False, True),
        ("tl:q-peb", True): (True, False),
        ("tl:standard", True): (False, False),
        ("tl:ta", True): (False, True),
        ("tl:peb", True): (True, False),
        ("sb3:PPO", True): (True, False),
        ("sb3:A2C", True): (True, False),
        ("sb3:DQN", True): (True, False),
        ("sb3:DQN", False): (False, False),
        ("examples.cleanrl_ppo:make_buggy", True): (False, False),
        ("examples.cleanrl_ppo:make_fixed", True): (True, False),
    }
    [no_timeout_row] = [r for r in shipped if not handles_timeouts(r)]
    assert no_timeout_row["overrides"] == no_timeouts
    assert all(result["code_version"] and result["created"] for result in shipped)


def test_the_newest_row_of_each_target_and_settings_is_shown_measured_ones_first():
    def row(key, target, created, settings=None, shipped=False):
        result = {"target": target, "settings": settings or {}}
        return {"key": key, "result": result, "created": created, "shipped": shipped}

    rows = [
        row("k5", "a", 5),
        row("k4", "s2", 4, shipped=True),
        row("k3", "b", 3),
        row("k2", "a", 2),
        row("k1", "a", 1, {"x": 1}),
        row("k0", "s1", 0, shipped=True),
    ]
    shown = newest_per_setting(rows, shipped_order=["k0", "k4"])
    assert [r["key"] for r in shown] == ["k5", "k3", "k1", "k0", "k4"]


def test_the_table_states_the_exact_values_of_each_treatment():
    text = table_html([])
    assert "bootstraps 1.000" in text
    assert "stops 0.263–0.357" in text and "stops 0.666–0.735" in text
    assert "time-aware 0.928 → 0.100" in text and "tl probe mymodule:make_agent" in text


def test_the_page_shows_the_shipped_rows_and_a_new_probe_after_refresh(served, browser):
    serve, store = served
    page = open_dashboard(browser, serve.url, width=1280, height=720, scene=False)
    choose_view(page, TITLE)
    for target in shipped_targets():
        page.get_by_text(target, exact=True).first.wait_for(timeout=20_000)
    assert page.get_by_text("shipped, ").count() == len(shipped_targets())
    assert page.get_by_text(NEW_TARGET, exact=True).count() == 0
    dismiss_notifications(page)
    save_page(page, "probe-results-1280x720")
    command = page.get_by_text("Probe your own learner:")
    command.scroll_into_view_if_needed()
    assert command.is_visible()
    save_page(page, "probe-results-1280x720-command")

    quick = ["--probes", "constant", "--steps", "2000", "--store", str(store)]
    probed = subprocess.run(
        [sys.executable, "-m", "tl_core.cli", "probe", NEW_TARGET, *quick],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert probed.returncode == 0, probed.stderr
    page.wait_for_timeout(500)
    assert page.get_by_text(NEW_TARGET, exact=True).count() == 0  # not before Refresh
    page.get_by_role("button", name="Refresh").click()
    page.get_by_text(NEW_TARGET, exact=True).first.wait_for(timeout=10_000)
    assert page.get_by_text("measured, ").count() == 1
    page.close()

    wide = open_dashboard(browser, serve.url, width=1920, height=1080, scene=False)
    choose_view(wide, TITLE)
    wide.get_by_text(NEW_TARGET, exact=True).first.wait_for(timeout=20_000)
    dismiss_notifications(wide)
    save_page(wide, "probe-results-1920x1080")
    wide.close()

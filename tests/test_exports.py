"""The Export folder in a real browser: data as CSV and JSON, the plot as SVG, the 3D scene as a
PNG, and a recording that reads back and plays in viser's static client.

One `tl serve` and one page for the module. The two-goal data is checked against the exact
solution, the Last Moment plot's download against the chosen format, the photo-finish lanes
against what a lane can hold, and the recording against viser's file format.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import subprocess
import sys
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.exports import Table, agent_part, csv_bytes, json_bytes, on_white
from app.plot_window import plot_config
from app.recording import RecordingError, in_view, read_recording
from app.views import view_title
from tests.dashboard_support import (
    ServeProcess,
    choose_option,
    choose_view,
    save_page,
    wait_until_status,
)
from tl_core.analysis.last_moment import exact_p_jump
from tl_core.analysis.two_goal import exact_q
from tl_core.envs.two_goal_gridworld import two_goal_model
from tl_core.paths import data_dir
from tl_core.time_limits import PEB, STANDARD, TIME_AWARE

TWO_GOAL_COLUMNS = [
    "agent",
    "seeds",
    "remaining_time",
    "cell",
    "row",
    "column",
    "goal",
    "value",
    "greedy_action",
    "exact_value",
]
LANE_COLUMNS = [
    "agent",
    "seed",
    "policy_step",
    "time_limit",
    "episodes",
    "step",
    "x",
    "targets",
    "last_steps",
    "last_ended_by",
    "last_return",
    "last_final_x",
    "last_targets",
]
AGENTS = {"Standard": STANDARD, "TA": TIME_AWARE, "PEB": PEB}


@pytest.fixture(scope="module")
def serve(tmp_path_factory):
    process = ServeProcess(tmp_path_factory.mktemp("exports") / "runs.sqlite")
    yield process
    process.stop()


@pytest.fixture(scope="module")
def page(serve, browser):
    """The module's page. The first page of a fresh server waits while it adds the shipped
    runs to its store (it imports torch): on a busy machine, well over a minute."""
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(serve.url)
    page.get_by_role("combobox", name="View").wait_for(timeout=150_000)
    yield page
    page.close()


def visible(locator):
    return locator.filter(visible=True).first


def button(page, name: str):
    return visible(page.get_by_role("button", name=name, exact=True))


def open_export_folder(page) -> None:
    visible(page.get_by_text("Export", exact=True)).click()
    button(page, "CSV").wait_for(timeout=10_000)


def download(page, target, timeout: float = 30.0) -> tuple[str, bytes]:
    """Click `target`; the file the browser saves: (its name, its bytes)."""
    with page.expect_download(timeout=timeout * 1000) as info:
        target.click()
    saved = info.value
    return saved.suggested_filename, Path(saved.path()).read_bytes()


def csv_rows(content: bytes) -> tuple[list[str], list[dict[str, str]]]:
    reader = csv.DictReader(io.StringIO(content.decode("utf-8")))
    return list(reader.fieldnames or []), list(reader)


CANVAS_SIZE = """() => {
    const c = [...document.querySelectorAll('canvas')].sort((a, b) => b.width - a.width)[0];
    return [c.clientWidth, c.clientHeight, window.devicePixelRatio];
}"""


def check_canvas_size(page, size: tuple[int, int]) -> None:
    """`size` is one the 3D canvas draws at: its shape on the page, at a resolution between
    the lowest the browser's adaptive resolution goes to (0.75) and the screen's."""
    width, height, ratio = page.evaluate(CANVAS_SIZE)
    assert size[0] / size[1] == pytest.approx(width / height, abs=0.01)
    assert 0.74 * width * ratio <= size[0] <= width * ratio + 1


def check_scene_png(page, content: bytes) -> None:
    """A PNG of the canvas's size, with a scene on it (not one flat colour)."""
    assert content.startswith(b"\x89PNG\r\n\x1a\n")
    image = Image.open(io.BytesIO(content))
    check_canvas_size(page, image.size)
    pixels = np.asarray(image.convert("RGB"), dtype=np.int16)
    drawn = (np.abs(pixels - pixels[0, 0]).sum(-1) > 30).mean()
    assert drawn > 0.02, f"only {drawn:.1%} of the render differs from its corner"


def save_export_folder(page, name: str, sizes=((1280, 720),)) -> None:
    """The page with its Export folder in sight (its last control, the recording's button,
    scrolled into view; the mouse away from the panel), at each size."""
    for width, height in sizes:
        page.set_viewport_size({"width": width, "height": height})
        page.mouse.move(5, height - 5)
        page.wait_for_timeout(600)
        button(page, "Record the scene (.viser)").scroll_into_view_if_needed()
        save_page(page, f"{name}-{width}x{height}")
    page.set_viewport_size({"width": 1280, "height": 720})


# -- the parts, without a browser ---------------------------------------------------------------


def test_a_table_holds_plain_values_and_refuses_ragged_rows():
    table = Table.of(("a", "b"), [(np.float32(0.5), float("nan")), (np.int64(3), None)])
    assert table.rows == ((0.5, None), (3, None))
    assert csv_bytes(table) == b"a,b\n0.5,\n3,\n"
    document = json.loads(json_bytes(table, {"view": "v"}))
    assert document["view"] == "v" and document["columns"] == ["a", "b"]
    assert document["rows"] == [{"a": 0.5, "b": None}, {"a": 3, "b": None}]
    with pytest.raises(ValueError, match="row 1 has 1 values for 2 columns"):
        Table.of(("a", "b"), [(1, 2), (3,)])


def test_file_names_plot_formats_and_renders():
    assert agent_part({"compare": True, "ta": True}) == "all"
    assert agent_part({}) == "all"
    assert agent_part({"compare": False, "ta": True, "peb": True}) == "ta-peb"
    assert agent_part({"compare": False, "ta": False, "peb": False}) == "standard"
    assert plot_config("svg", "x")["toImageButtonOptions"] == {
        "format": "svg",
        "filename": "x",
        "scale": 1,
    }
    with pytest.raises(ValueError, match="png or svg"):
        plot_config("jpeg", "x")
    transparent = np.zeros((2, 2, 4), dtype=np.uint8)
    transparent[0, 0] = (10, 20, 30, 255)
    white = on_white(transparent)
    assert white[0, 0].tolist() == [10, 20, 30] and white[1, 1].tolist() == [255, 255, 255]


def test_what_a_recording_of_a_view_keeps_and_what_it_refuses():
    root = "/views/photo-finish"
    assert in_view(root, root) and in_view(root + "/lane0/label", root)
    assert in_view("/views", root) and in_view("", root)  # its ancestors, the root's pose
    assert not in_view("/views/photo-finish-2", root) and not in_view("/views/two-goal", root)
    with pytest.raises(RecordingError, match=r"not a \.viser recording"):
        read_recording(b"\x10\x00\x00\x00\x00\x00\x00\x00garbage")


# -- a tabular view -------------------------------------------------------------------------------


def test_the_two_goal_exports_hold_the_grids_values_and_the_exact_solution(page):
    wait_until_status(page, "9 runs: 9 done")
    open_export_folder(page)
    save_export_folder(page, "export-two-goal")
    name, content = download(page, button(page, "CSV"))
    assert name == "two-goal-all.csv"
    columns, rows = csv_rows(content)
    assert columns == TWO_GOAL_COLUMNS
    model = two_goal_model()
    assert len(rows) == 3 * model.n_states
    assert {row["agent"] for row in rows} == set(AGENTS)
    for row in rows:
        agent, state = AGENTS[row["agent"]], int(row["cell"])
        assert (row["goal"] == "True") == bool(model.terminal[state])
        if model.terminal[state]:
            assert row["value"] == row["exact_value"] == ""
            continue
        q = exact_q(agent, 3, 0.99)
        exact = (q[int(row["remaining_time"])] if agent.time_aware else q)[state].max()
        assert float(row["exact_value"]) == pytest.approx(exact, abs=1e-9)
        assert row["greedy_action"] in model.action_names
        assert int(row["seeds"]) == 3
    time_aware = [row for row in rows if row["agent"] == "TA" and row["goal"] == "False"]
    errors = [abs(float(r["value"]) - float(r["exact_value"])) for r in time_aware]
    assert np.mean(errors) < 0.5, errors  # tabular Q-learning converges to the optimum

    name, content = download(page, button(page, "JSON"))
    assert name == "two-goal-all.json"
    document = json.loads(content)
    assert document["view"] == "two-goal"
    assert document["title"] == view_title("two-goal")
    assert document["settings"] == {
        "ta": False,
        "peb": False,
        "compare": True,
        "gamma": 0.99,
        "time_limit": 3,
        "seeds": 3,
    }
    assert document["code_version"]["package"]
    assert document["columns"] == TWO_GOAL_COLUMNS
    assert len(document["rows"]) == len(rows)
    first = document["rows"][0]
    assert first["value"] == pytest.approx(float(rows[0]["value"]))

    name, content = download(page, button(page, "Scene image (PNG)"))
    assert name == "two-goal-all-scene.png"
    check_scene_png(page, content)


# -- a plot ---------------------------------------------------------------------------------------


def test_the_last_moment_plot_downloads_as_svg_once_svg_is_chosen(page):
    choose_view(page, view_title("last-moment"))
    wait_until_status(page, "6 runs: 6 done")
    open_export_folder(page)
    save_export_folder(page, "export-last-moment", ((1280, 720), (1920, 1080)))
    modebar = page.locator(".modebar-btn[data-title^='Download plot']").filter(visible=True)
    assert modebar.first.get_attribute("data-title").lower() == "download plot as a png"
    choose_option(page, "Plot download", "SVG")
    page.locator(".modebar-btn[data-title='Download plot']").filter(visible=True).wait_for(
        timeout=10_000
    )
    name, content = download(page, modebar.first)
    assert name == "last-moment-all.svg"
    assert content.lstrip().startswith(b"<svg") and b"</svg>" in content

    _, content = download(page, button(page, "JSON"))
    document = json.loads(content)
    assert document["columns"] == [
        "agent",
        "seeds",
        "remaining_time",
        "learned_p_jump",
        "exact_p_jump",
    ]
    limit, gamma = document["settings"]["time_limit"], document["settings"]["gamma"]
    rows = document["rows"]
    assert len(rows) == 2 * limit and {row["agent"] for row in rows} == {"Standard", "TA"}
    for row in rows:
        exact = exact_p_jump(AGENTS[row["agent"]], limit, gamma)[row["remaining_time"] - 1]
        assert row["exact_p_jump"] == pytest.approx(exact)
        assert 0.0 <= row["learned_p_jump"] <= 1.0


# -- a MuJoCo view --------------------------------------------------------------------------------


def test_the_photo_finish_exports_each_lanes_agent_policy_and_last_episode(page):
    choose_view(page, view_title("photo-finish"))
    page.get_by_text("policy after").first.wait_for(timeout=60_000)
    open_export_folder(page)
    save_export_folder(page, "export-photo-finish")
    for _ in range(20):  # until a lane has finished an episode (300 steps: 2.4 s)
        name, content = download(page, button(page, "CSV"))
        columns, rows = csv_rows(content)
        if any(row["last_steps"] for row in rows):
            break
        page.wait_for_timeout(2000)
    assert name == "photo-finish-all.csv"
    assert columns == LANE_COLUMNS
    assert sorted(row["agent"] for row in rows) == ["Standard", "TA"]
    for row in rows:
        assert int(row["seed"]) >= 0 and int(row["policy_step"]) > 0
        assert int(row["time_limit"]) == 300 and 0 <= int(row["step"]) <= 300
        assert float(row["x"]) > -5.0  # the hopper's x, where it is now
    ended = [row for row in rows if row["last_steps"]]
    assert ended, rows
    for row in ended:
        assert 0 < int(row["last_steps"]) <= 300
        assert row["last_ended_by"] in ("terminated", "time limit")
        if row["last_ended_by"] == "time limit":
            assert int(row["last_steps"]) == 300  # truncated exactly at T
        assert float(row["last_final_x"]) > -5.0

    name, content = download(page, button(page, "JSON"))
    document = json.loads(content)
    assert name == "photo-finish-all.json"
    assert document["view"] == "photo-finish" and document["settings"]["time_limit"] == 300
    assert [row["agent"] for row in document["rows"]] == [row["agent"] for row in rows]

    name, content = download(page, button(page, "Scene image (PNG)"))
    assert name == "photo-finish-all-scene.png"
    check_scene_png(page, content)


def test_a_recording_holds_the_scene_and_its_timed_updates_and_plays_back(page, browser, tmp_path):
    """Two seconds of the photo finish's scene."""
    if page.get_by_role("combobox", name="View").input_value() != view_title("photo-finish"):
        choose_view(page, view_title("photo-finish"))
        page.get_by_text("policy after").first.wait_for(timeout=60_000)
        open_export_folder(page)
    seconds = page.get_by_role("textbox").filter(visible=True)
    field = seconds.nth(seconds.count() - 1)  # the folder's last number: the recording's
    field.fill("2")
    field.press("Enter")
    page.wait_for_timeout(500)
    name, content = download(page, button(page, "Record the scene (.viser)"), timeout=60)
    assert name.startswith("photo-finish-all-") and name.endswith(".viser")
    assert (data_dir() / "recordings" / name).read_bytes() == content

    recording = read_recording(content)
    assert recording["viserVersion"]
    assert recording["durationSeconds"] == pytest.approx(2.0, abs=0.2)
    messages = recording["messages"]
    times = [t for t, _ in messages]
    assert times == sorted(times)
    root = "/views/photo-finish"
    named = [(t, m) for t, m in messages if m.get("name")]
    assert all(
        m["name"] == root or m["name"].startswith(root + "/") or root.startswith(m["name"] + "/")
        for _, m in named
    ), "another view's nodes"
    created = {m["name"]: m["type"] for t, m in messages if t == 0 and "props" in m}
    assert created[f"{root}/lane0/label"] == "LabelMessage"
    assert created[f"{root}/lane1/label"] == "LabelMessage"
    assert "BatchedMeshesMessage" in created.values()  # the hoppers' geoms
    assert {"SetCameraPositionMessage", "SetCameraLookAtMessage"} <= {
        m["type"] for _, m in messages
    }
    updates = [t for t, m in messages if t > 0 and m.get("name", "").startswith(root + "/")]
    assert len(updates) > 20 and max(updates) - min(updates) > 1.0  # the hoppers moving
    assert max(updates) <= recording["durationSeconds"]
    play_back(browser, content, tmp_path)


class Quiet(SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        """No line per request in the test's output."""


def play_back(browser, content: bytes, folder: Path) -> None:
    """The recording in the static client that `viser-build-client` makes, from a plain
    HTTP server, as the README says."""
    viewer = folder / "viewer"
    build = Path(sys.executable).parent / "viser-build-client"
    subprocess.run([str(build), "--out-dir", str(viewer)], check=True, capture_output=True)
    (viewer / "recording.viser").write_bytes(content)
    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(viewer)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    try:
        with page.expect_console_message(lambda m: "File loaded" in m.text, timeout=30_000):
            page.goto(
                f"http://127.0.0.1:{server.server_address[1]}/index.html"
                "?playbackPath=recording.viser"
            )
        page.wait_for_timeout(2500)  # the labels are drawn from the second loop on
        for _ in range(12):  # each loop of the recording fades its scene in again
            page.wait_for_timeout(500)
            shot = Image.open(save_page(page, "export-recording-playback-1280x720"))
            scene = np.asarray(shot.convert("RGB"), dtype=np.int16)[150:640]  # below notices
            drawn = (np.abs(scene - scene[0, 0]).sum(-1) > 30).mean()
            if drawn > 0.01:
                break
        assert drawn > 0.01, f"the played recording draws {drawn:.1%} of the page"
    finally:
        page.close()
        server.shutdown()

"""The dashboard as a class meets it: what opens plays at once and starts no training.

One `tl serve` and one Chromium for the module. Opening every view must start no PPO run
(the store then holds no PPO run that was ever started or queued); a view whose settings
have a stored or shipped policy plays it from its first frames (never an "untrained"
policy); settings with nothing stored or shipped (Fig. 3's Ant) say so and offer Train with an
estimate.
"""

from __future__ import annotations

import itertools
import re
import sqlite3
import time
import urllib.parse

import numpy as np
import pytest

from app.share_link import LinkState, page_url, parse_link
from app.views import VIEWS, view_title
from tests.dashboard_support import (
    ServeProcess,
    choose_option,
    choose_view,
    open_dashboard,
    save_page,
)
from tl_core.campaign.demos import demo_variant

SHIPPED_MUJOCO_VIEWS = ("photo-finish", "peb-hopper", "walker", "cube-pusher", "inverted-pendulum")


@pytest.fixture(scope="module")
def store_path(tmp_path_factory):
    return tmp_path_factory.mktemp("projector") / "runs.sqlite"


@pytest.fixture(scope="module")
def serve(store_path):
    process = ServeProcess(store_path)
    yield process
    process.stop()


def started_ppo_runs(store_path) -> int:
    """PPO runs queued, running or ever started (the imported ones were never started)."""
    with sqlite3.connect(f"file:{store_path}?mode=ro", uri=True) as db:
        (count,) = db.execute(
            "SELECT COUNT(*) FROM runs WHERE kind = 'ppo' "
            "AND (status != 'done' OR started IS NOT NULL)"
        ).fetchone()
    return count


def test_opening_every_view_starts_no_ppo_run(serve, browser, store_path):
    page = open_dashboard(browser, serve.url, 1280, 720, scene=False)
    for view_id in VIEWS:
        choose_view(page, view_title(view_id))
        page.wait_for_timeout(1500)
    page.wait_for_timeout(2000)  # a run requested on open would be queued by now
    assert started_ppo_runs(store_path) == 0
    page.close()


def test_settings_with_nothing_stored_say_so_and_offer_training_with_an_estimate(
    serve, browser, store_path
):
    """Fig. 3's Ant: nothing is shipped for Ant-v5 and the campaign has not committed it."""
    page = open_dashboard(browser, serve.url, 1280, 720, scene=False)
    choose_view(page, view_title("learning-curves"))
    choose_option(page, "Experiment", "Fig. 3: Ant TA vs PPO")
    page.get_by_text("nothing is stored or shipped for Ant-v5").first.wait_for(timeout=30_000)
    train = page.get_by_role("button", name=re.compile(r"^Train \(≈ \d+ min on this machine\)"))
    train.wait_for(timeout=10_000)
    minutes = int(re.search(r"≈ (\d+) min", train.inner_text()).group(1))
    basis = page.get_by_text(re.compile(r"steps/s per run")).first.inner_text()
    print(f"\nant: {train.inner_text()}; {basis}")
    assert minutes >= 1 and "none of Ant-v5 is stored" in basis
    save_page(page, "ant-nothing-stored-1280x720")
    assert started_ppo_runs(store_path) == 0
    page.close()


@pytest.mark.parametrize("view_id", SHIPPED_MUJOCO_VIEWS)
def test_a_shipped_agent_plays_from_the_first_frame(serve, browser, view_id):
    """The seconds from opening the view to its lanes playing trained policies, printed."""
    page = open_dashboard(browser, serve.url, 1280, 720)
    seen_untrained = []
    start = time.monotonic()
    choose_view(page, view_title(view_id))
    deadline = start + 60
    while time.monotonic() < deadline:
        text = page.locator("body").inner_text()
        if "untrained" in text:
            seen_untrained.append(text)
        if len(re.findall(r": policy after [\d,]+ training steps", text)) >= 2:  # both lanes
            break
        page.wait_for_timeout(100)
    seconds = time.monotonic() - start
    print(f"\n{view_id}: first trained frame {seconds:.1f} s after opening the view")
    assert not seen_untrained
    text = page.locator("body").inner_text()
    assert len(re.findall(r": policy after [\d,]+ training steps", text)) >= 2, text
    save_page(page, f"{view_id}-first-frame-1280x720")
    page.close()


# -- framing -----------------------------------------------------------------------------------

FRAMED_VIEWS = ("photo-finish", "two-goal", "cube-pusher")  # scenes with no plot window
WINDOWS = ((1280, 720), (1920, 1080), (1024, 768), (390, 844))
EDGE = 3  # px along the free part's edges that must show only the background


def free_canvas(page, name: str) -> np.ndarray:
    """Where the content is drawn in the canvas's free part (above the phone's panel sheet),
    as a mask; the page is saved as a test artifact."""
    from io import BytesIO

    from PIL import Image

    for button in page.locator(".mantine-Notification-closeButton").all():
        button.click()  # software rendering's warning would count as content
    page.wait_for_timeout(400)
    box = page.locator("canvas").first.bounding_box()
    png = page.screenshot(path=str(save_page(page, name)))
    image = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=np.int16)
    left, top = round(box["x"]), round(box["y"])
    canvas = image[top : top + round(box["height"]), left : left + round(box["width"])]
    width, height = canvas.shape[1], canvas.shape[0]
    if width < 576 and height > width:
        canvas = canvas[: int(height * 0.4)]
    return np.abs(canvas - 255).sum(-1) > 40


def assert_framed(mask: np.ndarray, what: str) -> None:
    height, width = mask.shape
    ys, xs = np.nonzero(mask)
    assert len(xs), f"{what}: nothing drawn"
    for side, strip in {
        "left": mask[:, :EDGE], "right": mask[:, -EDGE:],
        "top": mask[:EDGE], "bottom": mask[-EDGE:],
    }.items():  # fmt: skip
        assert not strip.any(), f"{what}: content cut off at the {side}"
    filled = max((xs.max() - xs.min()) / width, (ys.max() - ys.min()) / height)
    # labels are fitted at their largest (a canvas's pixel ratio is not known exactly)
    assert filled > 0.7, f"{what}: the content fills only {filled:.0%} of the canvas"


@pytest.mark.parametrize("width,height", WINDOWS)
def test_each_scene_fits_the_window_with_nothing_cut_off(serve, browser, width, height):
    page = open_dashboard(browser, serve.url, width, height)
    for view_id in FRAMED_VIEWS:
        choose_view(page, view_title(view_id))
        page.wait_for_timeout(2500)
        name = f"framing-{view_id}-{width}x{height}"
        assert_framed(free_canvas(page, name), name)
    page.close()


def test_a_resized_window_is_framed_again(serve, browser):
    page = open_dashboard(browser, serve.url, 1280, 720)
    choose_view(page, view_title("photo-finish"))
    page.wait_for_timeout(2500)
    assert_framed(free_canvas(page, "framing-resize-before-1280x720"), "1280x720")
    page.set_viewport_size({"width": 1024, "height": 768})
    page.wait_for_timeout(2500)
    assert_framed(free_canvas(page, "framing-resize-after-1024x768"), "resized to 1024x768")
    page.close()


# -- links that reopen a view -----------------------------------------------------------------


LINKED = LinkState(
    "photo-finish",
    # the photo finish trained as Baselines' ppo2 trains (why-fig5-ppo2-ten-seeds)
    {
        "ta": True,
        "peb": False,
        "compare": False,
        "ppo2": True,
        "gamma": 0.99,
        "time_limit": 300,
        "seeds": 1,
    },
    lesson="time-awareness-in-control",
    step=1,
)


def host_of(url: str) -> str:
    return url.split("//", 1)[1].rstrip("/")


def test_a_link_is_read_back_with_every_bad_value_named():
    from app.share_link import ViewLimits

    limits = ViewLimits(gamma=True, ppo2=True, time_limit=(100, 1000), max_seeds=10)
    path = "/link?" + urllib.parse.urlencode(LINKED.query())
    state, problems = parse_link(path, VIEWS, lambda _view: limits, {LINKED.lesson: 2}, "two-goal")
    assert state == LINKED and problems == []
    no_ppo2 = ViewLimits(gamma=True, ppo2=False, time_limit=(100, 1000), max_seeds=10)
    bad = "/link?view=photo-finish&ta=maybe&ppo2=1&gamma=7&T=abc&seeds=99&step=9&lesson=nope&x=1"
    state, problems = parse_link(bad, VIEWS, lambda _view: no_ppo2, {}, "two-goal")
    assert state == LinkState("photo-finish")  # every bad value left to its default
    assert len(problems) == 7, problems  # a step of no lesson is not named twice
    state, problems = parse_link(
        "/link?lesson=a&step=9", VIEWS, lambda _view: limits, {"a": 2}, "two-goal"
    )
    assert (state.lesson, state.step) == ("a", 0) and "1 to 2" in problems[0]
    state, problems = parse_link("/link?view=nowhere", VIEWS, lambda _: limits, {}, "two-goal")
    assert state.view == "two-goal" and "no view 'nowhere'" in problems[0]


def test_a_shared_link_reopens_the_view_its_settings_and_lesson_step(serve, browser):
    url = page_url(host_of(serve.url), LINKED)
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(url)
    page.get_by_text("Step 2 of 3").first.wait_for(timeout=30_000)
    picker = page.get_by_role("combobox", name="View")
    assert picker.input_value() == view_title("photo-finish")
    assert page.get_by_label("Time-aware (TA)").is_checked()
    assert page.get_by_label("Baselines' ppo2 training").is_checked()
    assert not page.get_by_label("Compare").is_checked()
    ppo2 = demo_variant("why-fig5-ppo2-ten-seeds", ("gamma0.99-ppo2",))
    seed = ppo2.demos["ta"].seed  # that investigation's typical TA seed plays at once
    page.get_by_text(re.compile(rf"TA \(seed {seed}\): policy after")).first.wait_for(
        timeout=30_000
    )
    assert "why-fig5-ppo2-ten-seeds" in page.locator("body").inner_text()
    page.get_by_role("button", name="Share link").click()
    shown = "() => [...document.querySelectorAll('input')].map(i => i.value)"
    page.wait_for_function(f"() => ({shown})().some(v => v.includes('websocket='))")
    link = next(v for v in page.evaluate(shown) if "websocket=" in v)
    assert link == url  # the link made here reopens exactly this
    save_page(page, "share-link-photo-finish-1280x720")
    page.close()


def test_a_link_with_bad_values_shows_the_defaults_and_says_why(serve, browser):
    socket = f"ws://{host_of(serve.url)}/link?view=photo-finish&T=99999&gamma=abc&seeds=0"
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(f"{serve.url}/?websocket={urllib.parse.quote(socket, safe='')}")
    page.get_by_text("Some of the link's values cannot be used").wait_for(timeout=30_000)
    text = page.locator("body").inner_text()
    assert "T='99999' is not a whole number in [100, 1000]" in text
    assert page.get_by_role("combobox", name="View").input_value() == view_title("photo-finish")
    save_page(page, "share-link-bad-values-1280x720")
    page.close()


# -- colour ------------------------------------------------------------------------------------

# Machado, Oliveira and Fernandes (2009), severity 1, on linear RGB
DICHROMACY = {
    "deuteranopia": np.array(
        [
            [0.367322, 0.860646, -0.227968],
            [0.280085, 0.672501, 0.047413],
            [-0.01182, 0.04294, 0.968881],
        ]
    ),
    "protanopia": np.array(
        [
            [0.152286, 1.052583, -0.204868],
            [0.114503, 0.786281, 0.099216],
            [-0.003882, -0.048116, 1.051998],
        ]
    ),
}
MIN_DELTA_E = 15.0  # CIE76: clearly different colours at a glance


def linear(rgb) -> np.ndarray:
    c = np.asarray(rgb, dtype=float) / 255
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def lab(linear_rgb: np.ndarray) -> np.ndarray:
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    t = xyz @ np.clip(linear_rgb, 0, 1) / np.array([0.95047, 1.0, 1.08883])
    f = np.where(t > 0.008856, np.cbrt(t), 7.787 * t + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def test_the_agents_colours_stay_apart_under_deuteranopia_and_protanopia():
    from app.colors import VARIANT_COLORS

    for name, matrix in DICHROMACY.items():
        for (a, rgb_a), (b, rgb_b) in itertools.combinations(VARIANT_COLORS.items(), 2):
            delta = np.linalg.norm(lab(matrix @ linear(rgb_a)) - lab(matrix @ linear(rgb_b)))
            assert delta >= MIN_DELTA_E, (name, a, b, delta)


def test_heat_maps_are_cividis_and_cells_without_preference_have_their_own_mark():
    from app.colors import probability_colors
    from app.plots.queue_heatmaps import heatmap_figure
    from tl_core.analysis.queue_of_cars import optimum_p_dangerous

    p, hopeless = optimum_p_dangerous(15, 0.99)
    figure = heatmap_figure([("TA", p), ("Optimum", p)], hopeless, 15)
    heat = [trace for trace in figure.data if trace.type == "heatmap"]
    marks = [trace for trace in figure.data if trace.type == "scatter"]
    assert heat[0].colorscale[0][1] == "#00224e"  # cividis: dark blue at 0, yellow at 1
    assert heat[0].colorscale[-1][1] == "#fee838"
    assert len(marks) == 2 and all(len(m.x) == int(hopeless.sum()) > 0 for m in marks)
    assert marks[0].marker.symbol == "x" and marks[0].marker.color == "white"
    np.testing.assert_array_equal(
        probability_colors(np.array([0.0, 1.0])), [[0, 34, 78], [254, 232, 56]]
    )


# -- plots that can be read from the back of a room -------------------------------------------

PLOT_VIEWS = ("learning-curves", "queue-of-cars", "last-moment", "inverted-pendulum")
SMALLEST_TEXT = """(root) => Math.min(...[...root.querySelectorAll('text, .u-legend, .u-label')]
    .filter(e => e.textContent.trim()).map(e => parseFloat(getComputedStyle(e).fontSize)))"""


def enlarged_plot(page):
    """The shown view's plot after one click on "Enlarge the plot" (if it is not large)."""
    enlarge = page.get_by_role("button", name="Enlarge the plot").locator("visible=true")
    if enlarge.count():
        enlarge.first.click()
    page.get_by_role("button", name="Shrink the plot").locator("visible=true").first.wait_for()
    page.wait_for_timeout(1500)
    return page.locator(".js-plotly-plot, .uplot").locator("visible=true").first


@pytest.mark.parametrize("size", [(1280, 720), (1920, 1080)])
def test_one_click_makes_every_plot_640_px_wide_with_labels_of_12_px(serve, browser, size):
    page = open_dashboard(browser, serve.url, *size)
    widths = {}
    for view_id in PLOT_VIEWS:
        choose_view(page, view_title(view_id))
        plot = enlarged_plot(page)
        box = plot.bounding_box()
        smallest = plot.evaluate(SMALLEST_TEXT)
        widths[view_id] = (round(box["width"]), smallest)
        canvas = page.locator("canvas").first.bounding_box()
        assert box["x"] >= canvas["x"] and box["x"] + box["width"] <= canvas["x"] + canvas["width"]
        save_page(page, f"{view_id}-plot-large-{size[0]}x{size[1]}")
    print(f"\nplots at {size}: (width px, smallest label px) {widths}")
    for view_id, (width, smallest) in widths.items():
        assert width >= 640, (view_id, width)
        assert smallest >= 12, (view_id, smallest)
    page.close()

"""The learning-curves view: mean ± standard error over seeds, throttled figure updates, and
the view in a real browser (the tabular curves, then Fig. 7's replay-buffer sweep)."""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np

from app.views.learning_curves import (
    EXPERIMENTS,
    EXPERIMENTS_BY_TITLE,
    FigureThrottle,
    LearningCurvesView,
    Line,
    Panel,
    curve_figure,
)
from tests.dashboard_support import choose_view, open_dashboard, save_page, wait_until_status
from tl_core.analysis.seeds import aggregate_curves
from tl_core.campaign.experiments import FIG3_CHEAP, FIG3_COSTLY
from tl_core.presets import get_preset, resolve
from tl_core.runs import specs_for
from tl_core.time_limits import PEB, STANDARD, TIME_AWARE

TITLE = "Learning curves (Figs. 3, 6, 7)"


def curve(steps, values, key="return"):
    return [{"step": s, key: v} for s, v in zip(steps, values, strict=True)]


def numpy_mean_and_stderr(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column-wise over the seeds that have a value (NaN: not reached)."""
    columns = [column[~np.isnan(column)] for column in table.T]
    mean = np.array([c.mean() for c in columns])
    stderr = np.array([c.std(ddof=1) / np.sqrt(len(c)) if len(c) > 1 else 0.0 for c in columns])
    return mean, stderr


# -- aggregation ----------------------------------------------------------------------------------


def test_tabular_seeds_sharing_steps_give_numpy_mean_and_standard_error():
    rng = np.random.default_rng(3)
    steps = np.arange(100, 2100, 100)
    table = rng.normal(size=(5, len(steps))).cumsum(axis=1)
    result = aggregate_curves([curve(steps, row) for row in table], "return")
    np.testing.assert_array_equal(result.steps, steps)
    np.testing.assert_allclose(result.mean, table.mean(axis=0))
    np.testing.assert_allclose(result.stderr, table.std(axis=0, ddof=1) / np.sqrt(5))
    assert result.count.tolist() == [5] * len(steps)


def test_ppo_seeds_of_different_lengths_average_the_seeds_that_reached_each_step():
    steps = [20480, 40960, 61440, 81920, 102400]
    rows = {0: [1.0, 4.0, 9.0, 16.0, 25.0], 1: [2.0, 3.0, 5.0], 2: [0.5, 6.0, 7.0, 12.0]}
    curves = [curve(steps[: len(v)], v) for v in rows.values()]
    table = np.full((3, 5), np.nan)
    for i, values in enumerate(rows.values()):
        table[i, : len(values)] = values
    mean, stderr = numpy_mean_and_stderr(table)
    # the longest curve need not come first
    for order in ([0, 1, 2], [1, 2, 0]):
        result = aggregate_curves([curves[i] for i in order], "return")
        np.testing.assert_array_equal(result.steps, steps)
        np.testing.assert_allclose(result.mean, mean)
        np.testing.assert_allclose(result.stderr, stderr)
        assert result.count.tolist() == [3, 3, 3, 2, 1]
    assert stderr[-1] == 0.0  # one seed: no spread to show


def test_seeds_evaluated_at_other_steps_are_interpolated_onto_the_furthest_seed():
    a = curve([2048, 4096, 6144, 8192], [0.0, 10.0, 20.0, 30.0], "discounted_return")
    b = curve([3000, 7000], [5.0, 45.0], "discounted_return")
    result = aggregate_curves([a, b], "discounted_return")
    np.testing.assert_array_equal(result.steps, [2048, 4096, 6144, 8192])
    b_on_grid = np.interp([4096, 6144], [3000, 7000], [5.0, 45.0])
    table = np.array([[0.0, 10.0, 20.0, 30.0], [np.nan, *b_on_grid, np.nan]])
    mean, stderr = numpy_mean_and_stderr(table)
    np.testing.assert_allclose(result.mean, mean)
    np.testing.assert_allclose(result.stderr, stderr)
    assert result.count.tolist() == [1, 2, 2, 1]


def test_missing_values_and_empty_seeds_are_left_out():
    with_gaps = [
        {"step": 10, "training_return": None},
        {"step": 20, "training_return": 4.0},
        {"step": 30, "training_return": 6.0},
    ]
    other = curve([10, 20, 30], [1.0, 2.0, 3.0], "training_return")
    result = aggregate_curves([with_gaps, [], other], "training_return")
    np.testing.assert_array_equal(result.steps, [10, 20, 30])
    np.testing.assert_allclose(result.mean, [1.0, 3.0, 4.5])
    assert result.count.tolist() == [1, 2, 2]
    assert len(aggregate_curves([[], []], "return")) == 0


# -- throttled figure updates ---------------------------------------------------------------------


class FakeClock:
    """Time that moves only when told, and timers that fire when it passes them."""

    def __init__(self) -> None:
        self.now = 0.0
        self.timers: list[list] = []  # [due, function, cancelled]

    def __call__(self) -> float:
        return self.now

    def call_later(self, delay: float, function):
        timer = [self.now + delay, function, False]
        self.timers.append(timer)
        return SimpleNamespace(cancel=lambda: timer.__setitem__(2, True))

    def advance_to(self, t: float) -> None:
        while True:
            due = [x for x in self.timers if x[0] <= t and not x[2]]
            if not due:
                break
            timer = min(due, key=lambda x: x[0])
            self.timers.remove(timer)
            self.now = max(self.now, timer[0])
            timer[1]()
        self.now = t


def test_fifty_curve_events_in_one_second_give_at_most_three_figures_and_the_last_one_shows():
    clock = FakeClock()
    points: list[dict] = []
    assigned: list = []  # what a plot handle's `figure` setter received

    def publish() -> None:
        line = Line("TA", (26, 115, 230), aggregate_curves([points], "return"))
        assigned.append((clock.now, curve_figure([Panel("", [line])], "return")))

    throttle = FigureThrottle(publish, hz=2.0, clock=clock, call_later=clock.call_later)
    for event in range(50):  # one curve event every 20 ms
        clock.advance_to(event * 0.02)
        points.append({"step": 100 * (event + 1), "return": float(event)})
        throttle.request()
    clock.advance_to(1.0)
    assert 2 <= len(assigned) <= 3
    times = [t for t, _ in assigned]
    assert all(later - earlier >= 0.5 for earlier, later in itertools.pairwise(times))
    clock.advance_to(5.0)  # nothing new: the trailing figure only
    assert len(assigned) <= 4
    newest = assigned[-1][1].data[-1]
    assert list(newest.x)[-1] == 5000 and list(newest.y)[-1] == 49.0


def test_stacked_panels_share_one_explicit_scale_that_shows_every_band():
    flat = aggregate_curves([curve([500, 1000], [-200.0, -200.0])], "return")
    learns = aggregate_curves(
        [curve([500, 1000], [-200.0, -20.0]), curve([500, 1000], [-200.0, -40.0])], "return"
    )
    panels = [
        Panel("Standard: without PEB", [Line("buffer 100", (0, 0, 0), flat)]),
        Panel("with PEB", [Line("buffer 100", (0, 0, 0), learns)]),
    ]
    figure = curve_figure(panels, "return")
    low, high = figure.layout.yaxis.range
    assert tuple(figure.layout.yaxis2.range) == (low, high)
    assert low < -200.0 and high > -30.0 + 10.0  # the upper band edge: mean -30 + s.e. 10
    assert [t.name for t in figure.data if t.showlegend] == ["buffer 100"]  # one legend entry
    assert [a.text for a in figure.layout.annotations] == ["Standard: without PEB", "with PEB"]


def test_a_cancelled_throttle_draws_nothing_more():
    clock = FakeClock()
    calls = []
    throttle = FigureThrottle(
        lambda: calls.append(clock.now), clock=clock, call_later=clock.call_later
    )
    throttle.request()
    clock.advance_to(0.1)
    throttle.request()
    throttle.cancel()
    clock.advance_to(3.0)
    assert calls == [0.0]


# -- Fig. 7's groups: one per (agent, buffer size), the preset read from the instance ------------


def bare_view(title: str, seeds: int) -> LearningCurvesView:
    """The view's run logic without a browser: controls as plain values."""
    view = LearningCurvesView.__new__(LearningCurvesView)
    experiment = EXPERIMENTS_BY_TITLE[title]
    view.experiment, view.preset = experiment, experiment.preset
    view.compare_variants, view.max_seeds = experiment.variants, 30
    view.compare_box = SimpleNamespace(value=True)
    view.gamma_slider = SimpleNamespace(value=1.0, label="γ")
    view.time_limit_slider = None
    view.seeds_slider = SimpleNamespace(value=seeds, label="Seeds")
    view.demos, view.demo_note = [], None  # View.__init__'s: no campaign agents to play
    return view


def test_fig7_trains_one_group_per_agent_and_buffer_size_over_the_presets_30_seeds():
    groups = bare_view("Fig. 7: experience replay", seeds=30).specs()
    capacities = (100, 1000, 10000, 100000)
    assert list(groups) == [
        f"{variant.label}, buffer {n}"
        for variant in (STANDARD, PEB, TIME_AWARE)
        for n in capacities
    ]
    for label, specs in groups.items():
        assert [spec.seed for spec in specs] == list(range(30))
        assert {spec.config["replay_capacity"] for spec in specs} == {int(label.split()[-1])}
        assert {spec.config["peb"] for spec in specs} == {label.startswith("PEB")}
        assert {spec.config["time_aware"] for spec in specs} == {label.startswith("TA")}
        assert {spec.preset for spec in specs} == {"difficult-gridworld-replay"}


def test_fig3_and_fig6_compare_their_own_agents_on_their_own_preset():
    hopper = bare_view("Fig. 3: Hopper TA vs PPO", seeds=2).specs()
    assert list(hopper) == ["TA", "Standard"]
    assert {s.config["env_id"] for s in hopper["TA"]} == {"Hopper-v5"}
    assert [s.seed for s in hopper["TA"]] == [0, 1000]
    cube = bare_view("Fig. 6: Cube pusher PEB", seeds=1).specs()
    assert list(cube) == ["PEB", "Standard"]
    assert cube["PEB"][0].config["peb"] and cube["PEB"][0].kind == "ppo"


def test_each_campaign_experiment_asks_for_exactly_its_campaign_variants_runs():
    """At a campaign variant's γ and its seed count, the view's runs are the variant's own
    (their keys equal), so its committed runs are shown and Train has nothing left to do."""
    from tl_core.campaign.experiments import BY_NAME
    from tl_core.campaign.runner import variant_specs

    linked = [e for e in EXPERIMENTS if e.campaign is not None]
    assert {e.campaign[0] for e in linked} >= {
        "fig5-photo-finish", "fig6-hopper", "fig6-walker", "fig6-cube-pusher", "fig7-replay",
        *(f"fig3-{task}" for task in FIG3_CHEAP + FIG3_COSTLY),
    }  # fmt: skip
    for experiment in linked:
        campaign = BY_NAME[experiment.campaign[0]]
        for name in experiment.campaign[1]:
            variant = next(v for v in campaign.variants if v.name == name)
            gamma, _ = resolve(get_preset(campaign.preset), list(variant.overrides))
            view = bare_view(experiment.title, seeds=len(campaign.seeds))
            view.gamma_slider.value = gamma.gamma
            asked = {spec.key for specs in view.specs().values() for spec in specs}
            runs = {spec.key for spec in variant_specs(campaign, variant)}
            if experiment.sweep_label:  # Fig. 7: one variant per buffer size, TA besides
                buffer = dict(o.split("=") for o in variant.overrides)["replay_capacity"]
                asked = {
                    spec.key
                    for label, specs in view.specs().items()
                    if label.endswith(f"buffer {buffer}") and not label.startswith("TA")
                    for spec in specs
                }
            assert asked == runs, (experiment.title, name)


def test_a_curves_only_campaign_run_is_shown_by_the_curves_and_never_stands_in_for_a_policy(
    tmp_path,
):
    """Fig. 7's committed runs ship no tables: imported, each is a finished run with its
    curve, which the learning curves show; a view that plays policies skips it when it
    looks for the nearest stored run."""
    from app.views.base import View
    from tl_core.campaign.demos import CURVES_ONLY, import_variant
    from tl_core.campaign.results import committed
    from tl_core.runs.store import RunStore

    store = RunStore(tmp_path / "runs.sqlite")
    results = committed()
    keys = import_variant(store, "fig7-replay", "buffer100", results)
    assert len(keys) == 60  # standard and PEB, 30 seeds each
    assert import_variant(store, "fig7-replay", "buffer100", results) == []  # once
    for key in keys:
        row = store.find_reusable(key)
        assert row["status"] == "done" and row["metrics"][CURVES_ONLY]
        written = results.get(key)
        stored = store.curve(row["id"])
        assert [p["step"] for p in stored] == [p["step"] for p in written.curve]
        assert [p["return"] for p in stored] == [p["return"] for p in written.curve]
        assert store.latest_snapshot(row["id"]) is None  # no table, no policy

    rows = store.list(status="done")
    preset = get_preset("difficult-gridworld-replay")
    config, _ = resolve(preset, ["replay_capacity=50"])  # nothing stored at 50
    asked = {"Standard": specs_for(preset.name, preset.kind, config, STANDARD, [0, 1, 2])}
    missing = dict(asked)
    scene, curves = View.__new__(View), LearningCurvesView.__new__(LearningCurvesView)
    assert scene._stand_ins(rows, asked, missing) == {}
    assert list(curves._stand_ins(rows, asked, missing)) == ["Standard"]


def test_each_experiment_names_its_y_axis_from_its_resolved_config():
    titles = {
        experiment.title: experiment.y_title(resolve(get_preset(experiment.preset), [])[0])
        for experiment in EXPERIMENTS
    }
    assert titles["Two-Goal Gridworld"] == "return of the greedy policy (exact, T=3)"
    assert titles["Fig. 3: Reacher TA vs PPO"] == "return (deterministic policy, T=50)"
    assert titles["Fig. 6: Hopper PEB, T=200"] == "discounted return (γ=0.99, ≤3000 steps)"
    assert titles["Fig. 6: Cube pusher PEB"] == "targets per 1000 steps"
    assert len(EXPERIMENTS) == 18 and len({e.preset for e in EXPERIMENTS}) == 17


# -- in a real browser ----------------------------------------------------------------------------


def legend_texts(page) -> list[str]:
    return page.locator(".js-plotly-plot .legendtext").all_text_contents()


def open_view(browser, server):
    page = open_dashboard(browser, server.url, scene=False)
    choose_view(page, TITLE)
    return page


def test_tabular_learning_curves_show_each_agent(server, browser):
    page = open_view(browser, server)
    wait_until_status(page, "9 done", timeout=60)
    page.wait_for_timeout(1500)  # the figure follows at most twice a second
    save_page(page, "learning-curves")
    assert sorted(legend_texts(page)) == ["PEB", "Standard", "TA"]
    assert page.locator(".js-plotly-plot .scatterlayer .trace").count() == 6  # 3 bands, 3 lines
    page.close()


def test_fig7_shows_a_panel_per_agent_and_a_curve_per_buffer_size(server, browser):
    page = open_view(browser, server)
    page.get_by_role("combobox", name="Experiment").click()
    page.get_by_role("option", name="Fig. 7: experience replay", exact=True).click()
    wait_until_status(page, "36 done", timeout=300)  # 12 groups x 3 seeds x 30,000 steps
    page.wait_for_timeout(1500)
    save_page(page, "learning-curves-replay")
    legend = legend_texts(page)
    assert legend == ["buffer 100", "buffer 1,000", "buffer 10,000", "buffer 100,000"]
    plot = page.locator(".js-plotly-plot")
    assert plot.get_by_text("Standard: without PEB").count() == 1
    assert plot.get_by_text("with PEB", exact=True).count() == 1
    assert plot.get_by_text("TA: the remaining time in the table").count() == 1
    assert page.get_by_text("larger buffers learn slower").count() == 1
    page.close()


def test_the_photo_finish_runs_play_all_ten_seeds_from_the_campaign_without_training(
    server, browser
):
    """Choosing Fig. 5's Hopper shows the campaign's committed runs, ten seeds per agent, at
    once: nothing trains (γ=1's runs are the other variant's: see the keys' test above)."""
    page = open_view(browser, server)
    page.get_by_role("combobox", name="Experiment").click()
    page.get_by_role("option", name="Fig. 5: Hopper T=300 TA vs PPO", exact=True).click()
    wait_until_status(page, "20 runs: 20 done (20 from the store)", timeout=60)
    page.get_by_text("are shown at their settings without training").wait_for(timeout=10_000)
    page.wait_for_timeout(1500)
    save_page(page, "learning-curves-photo-finish")
    assert sorted(legend_texts(page)) == ["Standard", "TA"]
    assert page.get_by_text("mean ± standard error over 10 seeds").count() == 1
    page.close()

"""The "Learner" dropdown (Q-learning | REINFORCE | Both) and the behaviour ε slider of the
tabular views, against the exact answers, in the views' logic and over a real connection."""

from types import SimpleNamespace

import numpy as np
import pytest

from app.views.learners import BOTH, Q_LEARNING, REINFORCE, LearnerVariant, shown_variants
from app.views.two_goal import EPSILON_LABEL, TwoGoalView
from tests.dashboard_support import free_port
from tl_core import exact
from tl_core.envs.two_goal_gridworld import two_goal_model
from tl_core.time_limits import PEB, STANDARD, TIME_AWARE


def test_reinforce_is_shown_without_peb_and_beside_the_q_learners():
    both = shown_variants(BOTH, [STANDARD, TIME_AWARE, PEB])
    assert [v.label for v in both] == ["Standard", "TA", "PEB", "REINFORCE", "TA REINFORCE"]
    assert shown_variants(REINFORCE, [PEB]) == [LearnerVariant(STANDARD, REINFORCE)]
    assert len({v.color for v in both}) == len(both)


def bare_two_goal(learner: str, compare: bool = True) -> TwoGoalView:
    """The view's run logic without a browser: controls as plain values."""
    view = TwoGoalView.__new__(TwoGoalView)
    view.compare_box = SimpleNamespace(value=compare)
    view.ta_box, view.peb_box = SimpleNamespace(value=False), SimpleNamespace(value=True)
    view.learner_menu = SimpleNamespace(value=learner)
    view.gamma_slider = SimpleNamespace(value=0.99, label="γ")
    view.time_limit_slider = SimpleNamespace(value=3, label="Time limit T")
    view.seeds_slider = SimpleNamespace(value=2, label="Seeds")
    return view


def test_each_learner_trains_from_its_own_preset():
    groups = bare_two_goal(BOTH).specs()
    assert list(groups) == ["Standard", "TA", "PEB", "REINFORCE", "TA REINFORCE"]
    for label, specs in groups.items():
        reinforce = "REINFORCE" in label
        assert {s.config["algorithm"] for s in specs} == {"reinforce" if reinforce else "qlearning"}
        assert {s.preset for s in specs} == {
            "two-goal-gridworld-reinforce" if reinforce else "two-goal-gridworld"
        }
        assert [s.seed for s in specs] == [0, 1000]
    # PEB ticked without Compare: the Q-learner is PEB, REINFORCE is trained without it
    alone = bare_two_goal(REINFORCE, compare=False).specs()
    assert list(alone) == ["REINFORCE"] and not alone["REINFORCE"][0].config["peb"]
    assert list(bare_two_goal(Q_LEARNING, compare=False).specs()) == ["PEB"]


# -- over a real connection -------------------------------------------------------------------


@pytest.fixture(scope="module")
def dashboard(tmp_path_factory):
    from app.server import Dashboard

    board = Dashboard(port=free_port(), store=str(tmp_path_factory.mktemp("learners") / "r.db"))
    yield board
    board.stop()


def label_texts(client, prefix: str) -> dict[str, str]:
    """The latest text of each scene label whose name starts with `prefix`."""
    texts = {}
    for _, batch in client.frames:
        for message in batch:
            name = str(message.get("name", ""))
            if not name.startswith(prefix):
                continue
            text = message.get("props", {}).get("text")
            if text is None and message["type"] == "SceneNodeUpdateMessage":
                text = message.get("updates", {}).get("text")
            if isinstance(text, str):
                texts[name] = text
    return texts


def exact_in_labels(client, prefix: str, n_states: int) -> dict[int, str]:
    """The "(exact)" part written under each cell's value, by cell."""
    texts = label_texts(client, prefix)
    out = {}
    for state in range(n_states):
        text = texts.get(f"{prefix}value{state}", "")
        if "(" in text:
            out[state] = text.split("(")[1].rstrip(")")
    return out


def test_the_epsilon_slider_shows_the_exact_fixed_point_under_that_behaviour(dashboard):
    from tests.viser_client import ProtocolClient, run_coroutine

    model = two_goal_model()
    cells = np.flatnonzero(~model.terminal)
    prefix = "/views/two-goal/Standard/"

    def expected(epsilon: float) -> dict[int, str]:
        q = exact.epsilon_greedy_fixed_point(model, 3, 0.99, epsilon).q
        return {int(s): f"{q[s].max():.1f}" for s in cells}

    async def shown_after(client, seconds: float = 30.0) -> dict[int, str]:
        for _ in range(int(seconds / 0.25)):
            await client.receive(0.25)
            shown = exact_in_labels(client, prefix, model.n_states)
            if len(shown) == len(cells):
                return shown
        return exact_in_labels(client, prefix, model.n_states)

    async def scenario() -> None:
        client = ProtocolClient(dashboard.url)
        await client.connect()
        await client.wait_for_gui(EPSILON_LABEL)
        await client.set("Show the exact solution", True)
        assert await shown_after(client, 60.0) == expected(1.0)  # random actions, as trained
        for epsilon in (0.0, 0.4):  # a label unchanged by the new ε keeps its last text
            await client.set(EPSILON_LABEL, epsilon)
            for _ in range(40):  # the values redrawn under the new behaviour
                shown = await shown_after(client, 1.0)
                if shown == expected(epsilon):
                    break
            assert shown == expected(epsilon), epsilon
        assert expected(0.0) != expected(1.0)  # the behaviour moved the fixed point
        await client.close()

    run_coroutine(scenario(), timeout=240)


# -- in a real browser ----------------------------------------------------------------------------


def plotted_curves(page) -> dict[str, list[float]]:
    """The visible plot's traces by name, as plotly decoded them (`_fullData`)."""
    traces = page.evaluate(
        """() => Array.from(document.querySelectorAll('.js-plotly-plot'))
            .filter(plot => plot.offsetParent !== null)
            .flatMap(plot => plot._fullData.map(trace => [trace.name, Array.from(trace.y)]))"""
    )
    return {name: y for name, y in traces}


def test_last_moment_reinforce_plots_its_policy_beside_the_exact_answer(server, browser):
    from tests.dashboard_support import choose_view, open_dashboard, save_page, wait_until_status
    from tl_core.analysis.last_moment import exact_p_jump

    page = open_dashboard(browser, server.url, scene=False)
    choose_view(page, "The Last Moment problem")
    menu = page.get_by_role("combobox", name="Learner").locator("visible=true")
    menu.click()
    page.get_by_role("option", name=REINFORCE, exact=True).locator("visible=true").click()
    # The Q-learners' status also reads "6 done" until the change reaches the server, so the
    # plot itself says when REINFORCE's runs (3 seeds each) are in.
    for _ in range(240):
        page.wait_for_timeout(500)
        curves = plotted_curves(page)
        if "TA REINFORCE: learned" in curves and "REINFORCE: learned" in curves:
            break
    wait_until_status(page, "6 done")
    page.wait_for_timeout(1000)  # the plot is sent right after the status line
    curves = plotted_curves(page)
    save_page(page, "last-moment-reinforce")
    assert "Standard: learned" not in curves  # only the learner chosen
    # T=3: never jump without the time; with it, jump at the last step only (0.1: the softmax
    # approaches 0 and 1 without reaching them)
    for label, switches in (("REINFORCE", STANDARD), ("TA REINFORCE", TIME_AWARE)):
        exact_curve = exact_p_jump(switches, 3, 1.0)
        np.testing.assert_allclose(curves[f"{label}: exact"], exact_curve)
        np.testing.assert_allclose(curves[f"{label}: learned"], exact_curve, atol=0.1)
    page.close()

"""The public API (`tl_core.api`) against exact values, the lessons' claims and what static/
ships."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import plotly.graph_objects as go
import pytest

from tl_core import api, claims, exact
from tl_core.shipped import STATIC_DIR

T_TWO_GOAL, GAMMA_TWO_GOAL = 3, 0.99
CENTRE = 12  # (2, 2)
BESIDE_LOW_GOAL = 15  # (3, 0)


def claimed(name: str) -> float:
    return claims.CLAIMS[name].compute()


def test_exports_are_public_and_exist_and_importing_it_leaves_torch_out():
    assert all(not name.startswith("_") and hasattr(api, name) for name in api.__all__)
    code = "import sys; from tl_core import api; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# -- exact answers --------------------------------------------------------------------------


def test_last_moment_exact_values():
    assert api.solve(api.LAST_MOMENT, 2, 1.0, "time-unaware")["metrics"]["return"] == (
        pytest.approx(0.25)
    )
    best = api.last_moment_best_time_unaware(2)
    assert best.p_jump == pytest.approx(0.5) and best.value == pytest.approx(0.25)
    assert best.value == pytest.approx(claimed("last_moment_value_t2"))
    assert api.last_moment_best_time_unaware(3).p_jump == 0.0
    p = np.linspace(0, 1, 11)
    assert api.last_moment_return(3, p) == pytest.approx(-2 * p**2 + p**3)  # section 2.1
    q = api.time_limited_q(api.LAST_MOMENT, 3, 1.0)
    assert q[3, 0].max() == pytest.approx(claimed("last_moment_time_aware_return_t3")) == 1.0
    assert api.exact_p_jump("ta", 3).tolist() == [1.0, 0.0, 0.0]  # jumps with 1 step left
    assert api.exact_p_jump("standard", 2).tolist() == [0.5, 0.5]


def test_exact_q_is_the_table_each_agent_converges_to():
    args = (api.TWO_GOAL, T_TWO_GOAL, GAMMA_TWO_GOAL)
    model = api.model(api.TWO_GOAL)
    assert np.array_equal(api.exact_q("ta", *args), exact.backward_induction(model, 3, 0.99))
    assert np.array_equal(api.exact_q("ta+peb", *args), api.exact_q("ta", *args))
    assert np.array_equal(api.exact_q("peb", *args), exact.value_iteration(model, 0.99))
    fixed = exact.time_unaware_fixed_point(model, exact.uniform_policy(model), 3, 0.99)
    assert np.array_equal(api.exact_q("standard", *args), fixed)
    with pytest.raises(ValueError, match="unknown agent"):
        api.exact_q("tabular", *args)


def test_two_goal_leakage_matches_the_claims():
    q = api.time_unaware_q(api.TWO_GOAL, T_TWO_GOAL, GAMMA_TWO_GOAL)
    assert q[CENTRE].max() == pytest.approx(claimed("two_goal_centre_leaked_value"))
    assert round(q[3].max()) == 49 and round(q[BESIDE_LOW_GOAL].max()) == 19  # section 2.2
    papers = api.time_unaware_q(api.TWO_GOAL, T_TWO_GOAL, GAMMA_TWO_GOAL, continuation=2 / 3)
    assert papers[CENTRE].max() == pytest.approx(claimed("two_goal_centre_papers_recursion"))
    chance = api.perceived_continuation(api.TWO_GOAL, T_TWO_GOAL)
    assert chance[CENTRE] == pytest.approx(2 / 3, abs=1e-3)
    far = api.cells_heading_for_the_far_goal(q)
    assert len(far) == claimed("two_goal_cells_heading_for_the_far_goal")
    assert [api.cell_name(cell) for cell in far] == ["(1, 0)", "(2, 1)", "(3, 2)", "(4, 3)"]
    high, low = api.goals()
    assert (high, low) == (4, 20)
    assert api.moves_between(api.TWO_GOAL, CENTRE, high) == claimed("two_goal_centre_distance")
    assert api.moves_between(api.TWO_GOAL, BESIDE_LOW_GOAL, high) == claimed("two_goal_long_way")


def test_greedy_return_and_start_return_agree_with_solve():
    q = api.time_limited_q(api.TWO_GOAL, T_TWO_GOAL, GAMMA_TWO_GOAL)
    solved = api.solve(api.TWO_GOAL, T_TWO_GOAL, GAMMA_TWO_GOAL)["metrics"]["return"]
    assert api.greedy_return(api.TWO_GOAL, q, T_TWO_GOAL, GAMMA_TWO_GOAL, True) == (
        pytest.approx(solved)
    )
    assert api.start_return(api.TWO_GOAL, q[T_TWO_GOAL].max(-1)) == pytest.approx(solved)
    unlimited = api.time_unlimited_q(api.TWO_GOAL, GAMMA_TWO_GOAL)
    # the time-unlimited policy is worse than the optimum under the limit
    limited_return = api.greedy_return(api.TWO_GOAL, unlimited, T_TWO_GOAL, 0.99, False)
    assert limited_return < solved - 1
    maze = api.time_limited_q(api.DIFFICULT_GRIDWORLD, 200, 1.0)
    assert api.start_return(api.DIFFICULT_GRIDWORLD, maze[200].max(-1)) == -claimed(
        "difficult_gridworld_shortest_path"
    )


def test_probe_values_with_environment_options():
    reward, gamma = 1.0, 0.99
    for limit in (1000, 10_000):
        value = api.time_unaware_q(api.CONSTANT_PROBE, limit, gamma, options={"reward": reward})
        assert value.max() == pytest.approx(reward / (1 - gamma * (1 - 1 / limit)))
    assert api.time_unaware_q(
        api.CONSTANT_PROBE, 1000, gamma, options={"reward": reward}
    ).max() == pytest.approx(claimed("discussion_time_unaware_value_long_limit"))
    unlimited = api.time_unlimited_q(api.CONSTANT_PROBE, gamma, options={"reward": reward})
    assert unlimited.max() == pytest.approx(100.0)
    limited = api.time_limited_values(api.CONSTANT_PROBE, 25, 0.9)  # reward 0.1
    assert limited[25, 0] == pytest.approx(claimed("probe_time_aware_first_value"))
    assert limited[25, 0] == pytest.approx(0.1 * (1 - 0.9**25) / (1 - 0.9))


@pytest.mark.parametrize(
    "at_truncation,claim_b",
    [("bootstrap", "pitfall_bootstrap_value_b"), ("stop", "pitfall_stop_value_b"),
     ("reset", "pitfall_reset_value_b")],
)  # fmt: skip
def test_time_unaware_values_are_the_pitfalls_lessons(at_truncation, claim_b):
    values = api.time_unaware_values(api.LAST_STATE_PROBE, 5, 0.9, 0.0, at_truncation)
    assert values[1] == pytest.approx(claimed(claim_b))


def test_queue_of_cars():
    p, hopeless = api.queue_optimum_p_dangerous(15, 0.99)
    assert p.shape == (15, 9)
    assert np.flatnonzero(p[:, 0] > 0).max() + 1 == claimed("queue_slot0_latest_overtake")
    assert np.flatnonzero(~hopeless[:, 0]).min() + 1 == claimed("queue_slot0_hopeless_below")
    optimum = api.queue_optimum_return(15, 0.99)
    assert api.queue_return(p, 15, 0.99) == pytest.approx(optimum)
    assert api.queue_agreement(p, 15, 0.99) == 1.0
    best = api.queue_best_time_unaware(15, 0.99)
    assert best.deterministic_return <= best.stochastic_return < optimum
    table = api.time_limited_q(api.QUEUE_OF_CARS, 15, 0.99)
    assert np.array_equal(api.queue_p_dangerous(table, True, 15), p)


# -- training -------------------------------------------------------------------------------


def test_train_last_moment_learns_the_exact_plan():
    run = api.train("last-moment", "ta", seeds=range(3))
    assert run.seeds == (0, 1, 2) and run.agent == api.TIME_AWARE
    assert run.tables.shape == (3, 4, 2, 2)  # seeds, remaining time 0..3, states, actions
    assert api.p_jump(run.tables, True, 3).tolist() == api.exact_p_jump("ta", 3).tolist()
    assert run.returns == pytest.approx([1.0, 1.0, 1.0])
    assert run.curve.steps[-1] == run.config.steps and run.curve.mean[-1] == pytest.approx(1.0)
    shorter = api.train("last-moment", "standard", seeds=[0], time_limit=5)
    assert shorter.config.time_limit == 5 and shorter.tables.shape == (1, 2, 2)


def test_train_two_goal_reaches_the_exact_fixed_point():
    run = api.train("two-goal-gridworld", "standard", seeds=range(3))
    fixed = api.time_unaware_q(api.TWO_GOAL, T_TWO_GOAL, GAMMA_TWO_GOAL)
    assert np.abs(run.mean_table - fixed).max() <= 0.01 * np.abs(fixed).max()
    assert run.greedy_values.shape == (25,)
    assert run.summary["agent"] == "standard" and len(run.summary["values"]) == 5


def test_tabular_config_checks_what_it_is_given():
    config = api.tabular_config("two-goal-gridworld", "peb", gamma=0.5)
    assert (config.peb, config.time_aware, config.gamma) == (True, False, 0.5)
    assert "two-goal-gridworld" in api.tabular_presets()
    assert "hopper" not in api.tabular_presets()
    with pytest.raises(ValueError, match="PPO preset"):
        api.tabular_config("hopper")
    with pytest.raises(ValueError, match="gamma"):
        api.tabular_config("two-goal-gridworld", gamma=2.0)


# -- shipped results ------------------------------------------------------------------------


def test_shipped_queue_of_cars_agent_measures_what_the_manifest_says():
    names = api.shipped_names()
    manifest = json.loads((STATIC_DIR / "MANIFEST.json").read_text())["artifacts"]
    assert names == [e["name"] for e in manifest if e["kind"] == "checkpoint"]
    agent = api.load_shipped("queue-of-cars-ta")
    assert agent.time_aware and agent.agent == "ta" and agent.env_id == api.QUEUE_OF_CARS
    p = api.queue_p_dangerous(agent.policy, True, 15)
    assert api.queue_agreement(p, 15, 0.99) == pytest.approx(agent.manifest["metric"]["value"])
    with pytest.raises(KeyError, match="nothing named"):
        api.load_shipped("no-such-agent")


def test_values_along_an_episode_fall_for_the_time_aware_pendulum():
    agent = api.load_shipped("inverted-pendulum-ta")
    result = api.evaluate_shipped(agent, episodes=1)
    values = api.values_along_episode(agent)
    assert result["length"] == len(values) == agent.config["time_limit"]
    assert values[0] > 10 * values[-5] > 0  # Fig. 4: the value decays with the time left


def test_shipped_curves():
    raw = json.loads((STATIC_DIR / "curves" / "peb-hopper-peb.json").read_text())
    curve = api.shipped_curve("peb-hopper-peb", "discounted_return")
    assert curve.steps.tolist() == [p["step"] for p in raw]
    assert curve.mean.tolist() == pytest.approx([p["discounted_return"] for p in raw])
    assert np.all(curve.stderr == 0)  # one seed
    fig3 = api.shipped_curve_set("mujoco-ta-hopper-gamma1")
    assert set(fig3) == {"ta", "standard"}
    assert set(api.shipped_names("curves")) == {
        "mujoco-ta-hopper-gamma0.99",
        "mujoco-ta-hopper-gamma1",
    }


def test_campaign_results():
    runs = api.campaign_runs("fig5-photo-finish", "gamma1", "ta")
    assert len(runs) == claimed("photo_finish_seed_count")
    assert sum(bool(r.evaluation["photo_finish"]) for r in runs) == claimed(
        "photo_finish_ta_seeds_gamma1"
    )
    assert "gamma0.99" in api.campaign_experiments()["fig5-photo-finish"]
    curve = api.campaign_curve("fig7-replay", "buffer100", "peb")
    finals = [
        run.curve[-1]["return"] for run in api.campaign_runs("fig7-replay", "buffer100", "peb")
    ]
    assert curve.mean[-1] == pytest.approx(np.mean(finals)) and curve.count[-1] == 30
    demo = api.campaign_demo("fig5-photo-finish", "gamma1", "ta")
    assert demo.seed in {run.seed for run in runs}
    with pytest.raises(KeyError):
        api.campaign_runs("fig99")


def test_probe_answers_and_shipped_probe_results():
    answers = api.probe_answers("constant")
    assert list(answers) == ["constant T=5", "constant T=25"]
    assert api.probe_limits() == [5, 25]
    short = answers["constant T=5"]
    assert short["bootstraps at truncations"].first.low == pytest.approx(
        claimed("probe_bootstrap_value")
    )
    assert short["treats truncations as terminations"].first.high == pytest.approx(
        claimed("probe_td0_value_short_limit")
    )
    assert claimed("probe_gamma") == api.PROBE_GAMMA
    targets = [result["target"] for result in api.shipped_probe_results()]
    assert "tl:q-peb" in targets and "examples.cleanrl_ppo:make_buggy" in targets


# -- the rules, the claims and the plots ----------------------------------------------------


def test_rules_are_the_packages():
    assert api.td_target(1.0, 10.0, False, True, 0.9, peb=True) == pytest.approx(10.0)
    assert api.td_target(1.0, 10.0, False, True, 0.9, peb=False) == pytest.approx(1.0)
    assert not api.bootstraps(True, True, peb=True)
    assert api.remaining_time_feature(np.array([0, 15]), 15).tolist() == [1.0, -1.0]


def test_claims():
    assert api.claim("last_moment_value_t2") == pytest.approx(0.25)
    assert api.claim_text("last_moment_p_jump_t2") == "50%"
    assert api.paper_value("two_goal_value_beside_50") == 49.0
    assert "Last Moment" in api.claim_description("last_moment_jump_reward")
    assert set(api.claim_names()) == set(claims.CLAIMS)
    with pytest.raises(KeyError):
        api.claim("no_such_claim")


def test_plots():
    q = api.time_unaware_q(api.TWO_GOAL, T_TWO_GOAL, GAMMA_TWO_GOAL)
    grids = api.plot_grid_values({"a": q, "b": q})
    heatmaps = [trace for trace in grids.data if isinstance(trace, go.Heatmap)]
    assert len(heatmaps) == 2
    assert heatmaps[0].text[2][2].startswith(f"{q[CENTRE].max():.1f}")
    assert heatmaps[0].text[0][4] == "goal"
    curve = api.train("last-moment", "ta", seeds=range(2)).curve
    curves = api.plot_curves({"TA": curve, "other": curve})
    assert len(curves.data) == 4 and curves.data[1].line.color == api.agent_color("ta")
    assert api.agent_color("ta") == "#0072b2" and api.agent_label("ta+peb") == "TA+PEB"
    lines = api.plot_lines([0, 1], {"x": [0, 1], "y": [1, 0]}, dashed=["y"])
    assert lines.data[1].line.dash == "dash" and lines.data[0].line.dash is None
    bars = api.plot_bars(["a", "b"], {"standard": [1, 2]})
    assert bars.data[0].marker.color == api.agent_color("standard")
    maps = api.plot_heatmaps({"p": np.zeros((15, 9))}, y_start=1)
    assert maps.data[0].y[0] == 1 and maps.data[0].y[-1] == 15

"""`tl reproduce`: the report is offline HTML with the paper's claims, our measures and
verdicts, a PNG per figure, and a second call reuses the stored runs."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
import sys

import pytest

from tl_core.runs import RunStore

FIGURES = ("last-moment", "two-goal")


def reproduce(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", "reproduce", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reproduce")
    store = folder / "runs.sqlite"
    out = folder / "report"
    done = reproduce(*FIGURES, "--quick", "--out", str(out), "--store", str(store), "--json")
    assert done.returncode == 0, done.stderr
    return out, store, json.loads(done.stdout)


def test_each_claim_of_the_tabular_figures_holds(report):
    _, _, summary = report
    figures = {figure["figure"]: figure for figure in summary["figures"]}
    assert set(figures) == set(FIGURES)
    for figure in figures.values():
        assert figure["claims"], figure
        for claim in figure["claims"]:
            assert claim["verdict"] == "holds", claim
    # The Last Moment's measure is the exact one: 0.5 at T=2 for a time-unaware policy.
    measured = " ".join(c["measured"] for c in figures["last-moment"]["claims"])
    assert "0.5" in measured


def test_the_report_is_offline_html_labelled_quick_with_a_png_per_figure(report):
    out, _, summary = report
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "Quick mode" in page
    assert not re.search(r"<script[^>]+src=[\"']https?:", page)  # plotly is inlined
    assert not re.search(r"<link[^>]+href=[\"']https?:", page)
    for figure in summary["figures"]:
        assert html.escape(figure["title"]) in page
        for claim in figure["claims"]:
            assert html.escape(claim["claim"]) in page
            assert html.escape(claim["measured"]) in page
    if shutil.which("chromium") is None:
        pytest.skip("PNG export needs chromium")
    pngs = sorted((out / "figures").glob("*.png"))
    assert {png.name.rsplit("-", 1)[0] for png in pngs} == set(FIGURES)
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5_000


def test_a_second_call_trains_nothing_new(report, tmp_path):
    _, store, first = report
    runs_before = {run["id"] for run in RunStore(store).list()}
    again = reproduce(*FIGURES, "--quick", "--out", str(tmp_path), "--store", str(store), "--json")
    assert again.returncode == 0, again.stderr
    assert {run["id"] for run in RunStore(store).list()} == runs_before
    measures = [[c["measured"] for c in f["claims"]] for f in json.loads(again.stdout)["figures"]]
    assert measures == [[c["measured"] for c in f["claims"]] for f in first["figures"]]


CLAIM_KEYS = {"figure", "claim", "measure", "seeds", "per_seed", "mean", "se", "verdict"}


def test_the_default_report_reads_the_committed_campaign_and_trains_nothing(tmp_path):
    """Without --quick or --train the figures come from static/campaign/: the store gets no
    new run, and each claim carries its measure, its seeds and one number per seed."""
    from tl_core.campaign.results import CampaignResults

    committed = CampaignResults()
    store = tmp_path / "runs.sqlite"
    done = reproduce(*FIGURES, "--out", str(tmp_path / "report"), "--store", str(store), "--json")
    assert done.returncode == 0, done.stderr
    trained = [run for run in RunStore(store).list() if run["key"] not in committed]
    assert all(run["kind"] == "ppo" for run in trained), trained  # the shipped checkpoints
    claims = [c for f in json.loads(done.stdout)["figures"] for c in f["claims"]]
    assert claims
    for claim in claims:
        assert set(claim) >= CLAIM_KEYS, claim
        assert claim["verdict"] in ("holds", "fails", "inconclusive")
        for values in claim["per_seed"].values():
            assert len(values) == len(claim["seeds"])
    leak = next(c for c in claims if "leak" in c["claim"])
    assert leak["seeds"] == list(range(0, 10_000, 1000))
    assert min(leak["per_seed"]["leaking cells"]) > 0 and leak["verdict"] == "holds"
    assert any(c["analytic"] for c in claims)


def test_an_unknown_figure_is_a_usage_error(tmp_path):
    done = reproduce("fig-99", "--out", str(tmp_path))
    assert done.returncode == 2
    assert "unknown figure 'fig-99'" in done.stderr and "two-goal" in done.stderr


def test_fig6_claims_judge_seeds_and_never_hold_on_episodes_shorter_than_the_claim():
    """The PEB hopper's "hops for 10^6 steps" needs episodes of 10^6 steps; one seed is never
    enough for a difference to hold (its standard error is unknown)."""
    from tl_core.analysis.survival import survival_of_checkpoint
    from tl_core.reproduce.peb_control import _claims
    from tl_core.shipped import STATIC_DIR

    records = {
        agent: [survival_of_checkpoint(STATIC_DIR / f"checkpoints/peb-hopper-{agent}.pt", cap=600)]
        for agent in ("peb", "standard")
    }
    better, hops = _claims(("hopper-peb", 200), records, [0])
    assert better.per_seed["PEB survival"] == [records["peb"][0]["median_survival"]]
    assert better.verdict == "inconclusive" and hops.verdict == "inconclusive"
    assert records["peb"][0]["median_survival"] > records["standard"][0]["median_survival"]
    assert "600" in hops.measured


def test_fig6s_standard_agent_at_t1000_is_drawn_and_judged_beside_the_t300_panel():
    """The paper trains standard PPO "with the default time limit (T=1000) for comparison":
    it joins the Hopper's T=300 panel, not T=200's, and PEB trained at 300 is judged against
    it; a task without a shorter panel keeps its own."""
    from types import SimpleNamespace

    from tl_core.reproduce.peb_control import _short_training_claim, reference_panels

    def runs(*agents):
        return [SimpleNamespace(agent=a, seed=s) for a in agents for s in range(0, 3000, 1000)]

    groups = {
        ("hopper-peb", 200): runs("peb", "standard"),
        ("hopper-peb", 300): runs("peb", "standard"),
        ("hopper-peb", 1000): runs("standard"),
        ("walker-peb", 1000): runs("standard"),
    }
    assert reference_panels(groups) == {("hopper-peb", 1000): ("hopper-peb", 300)}

    def records(returns):
        return [
            {"mean_discounted_return": r, "median_survival": 300.0, "cap": 10**6} for r in returns
        ]

    key, reference = ("hopper-peb", 300), ("hopper-peb", 1000)
    verdicts = [
        _short_training_claim(key, records(peb), reference, records(std), groups).verdict
        for peb, std in (
            ([280, 282, 281], [260, 262, 261]),
            ([270, 250, 260], [262, 258, 259]),
            ([240, 241, 242], [260, 262, 261]),
        )
    ]
    assert verdicts == ["holds", "inconclusive", "fails"]
    claim = _short_training_claim(key, records([1, 2, 3]), reference, records([4, 5, 6]), groups)
    assert claim.seeds == [0, 1000, 2000] and "T=1000" in claim.claim
    assert claim.per_seed["standard (T=1000) discounted return"] == [4, 5, 6]


def test_fig6_is_judged_from_the_committed_seeds_and_reports_its_investigations(tmp_path):
    """Fig. 6's Hopper at T=200 as committed: the 10^6-step claim's verdict follows from the
    per-seed survival by its stated rule, and the sampled-action investigation's note gives
    the medians of its own committed evaluations."""
    import numpy as np

    from tl_core.campaign.results import CampaignResults
    from tl_core.reproduce.peb_control import SEEDS_THAT_HOP

    committed = CampaignResults()
    done = reproduce("peb-control", "--out", str(tmp_path / "report"), "--json")
    assert done.returncode == 0, done.stderr
    [figure] = json.loads(done.stdout)["figures"]
    hops = next(c for c in figure["claims"] if "10^6" in c["claim"] and "T=200" in c["claim"])
    survival = hops["per_seed"]["PEB survival"]
    assert hops["seeds"] == list(range(0, 10_000, 1000)) and len(survival) == 10
    share = np.mean([s >= 1_000_000 for s in survival])
    expected = "holds" if share >= SEEDS_THAT_HOP else "fails" if share <= 0.3 else "inconclusive"
    assert hops["verdict"] == expected
    sampled = [r.evaluation for r in committed.variant_runs("why-fig6-sampled", "T200-sampled")]
    assert len(sampled) == 20 and all(r["actions"] == "sampled" for r in sampled)
    [note] = [n for n in figure["notes"] if "why-fig6-sampled" in n]
    peb = [
        r["median_survival"]
        for r, run in zip(
            sampled, committed.variant_runs("why-fig6-sampled", "T200-sampled"), strict=True
        )
        if run.agent == "peb"
    ]
    assert f"PEB median survival {np.median(peb):,.0f} " in note
    # a subset of the seeds reads the investigation's same seeds only
    subset = reproduce("peb-control", "--seeds", "0,1000", "--out", str(tmp_path / "two"), "--json")
    assert subset.returncode == 0, subset.stderr
    [figure] = json.loads(subset.stdout)["figures"]
    assert not [n for n in figure["notes"] if "Traceback" in n or "Error" in n]
    [note] = [n for n in figure["notes"] if "why-fig6-sampled" in n]
    assert "(0 of 2 seeds reach" in note or "(1 of 2 seeds reach" in note


def test_an_investigation_with_both_agents_is_judged_by_fig5s_own_rule_under_its_name():
    """why-fig5-ppo2-ten-seeds becomes a claim of its own, judged as Fig. 5's is (7 of 10 TA
    photo finishes, at most 3 standard, TA ahead); the one-agent investigations stay notes."""
    from tl_core.campaign.experiments import BY_NAME, investigations_of
    from tl_core.reproduce.photo_finish import _claims, _judges_the_claim, judged_in

    judged = [e.name for e in investigations_of("Fig. 5") if _judges_the_claim(e)]
    assert judged == ["why-fig5-ppo2-ten-seeds"]

    def seeds(finishes: int, x: float) -> list[dict]:
        return [
            {
                "seed": seed,
                "photo_finish": index < finishes,
                "photo_finish_fraction": 1.0 if index < finishes else 0.0,
                "median_end_step": 298 if index < finishes else 260,
                "mean_final_x": x + 0.01 * index,
            }
            for index, seed in enumerate(range(0, 10_000, 1000))
        ]

    experiment = BY_NAME["why-fig5-ppo2-ten-seeds"]
    held = _claims({"ta": seeds(8, 7.0), "standard": seeds(1, 5.0)}, 0.99, 300)
    failed = _claims({"ta": seeds(6, 7.0), "standard": seeds(1, 5.0)}, 0.99, 300)
    [held], [failed] = (
        [judged_in(c, experiment) for c in held],
        [judged_in(c, experiment) for c in failed],
    )
    assert (held.verdict, failed.verdict) == ("holds", "fails")
    assert held.claim.startswith("γ=0.99, in why-fig5-ppo2-ten-seeds: the time-aware agent")
    assert held.seeds == list(range(0, 10_000, 1000))


class _Fig3Runs:
    """A reproduce context for Fig. 3's investigations: today's specs of each experiment,
    committed or not as told, and synthetic curves (TA's collapse in the second half or not)."""

    def __init__(self, committed: bool, ta_collapses: bool) -> None:
        from tl_core.reproduce.figure import Context

        self.campaign_specs = lambda *args: Context.campaign_specs(self, *args)
        self.seeds, self._committed, self.ta_collapses = None, committed, ta_collapses

    def committed(self, spec):
        return object() if self._committed else None

    def curve(self, spec):
        dip = spec.agent == "ta" and self.ta_collapses
        returns = [2000, 9000, 9350, 3000 if dip else 9350, 9350 + spec.seed / 1e4]
        return [{"step": 250_000 * i, "return": r} for i, r in enumerate(returns)]


def test_a_fig3_investigation_is_judged_by_fig3s_rule_under_its_name():
    """why-fig3-inverted-double-pendulum-ppo2 becomes claims of its own on both measures, by
    Fig. 3's rule (TA minus standard, 2 s.e.); not committed, a note says how to run it."""
    from tl_core.reproduce.mujoco_ta import MEASURES, investigations

    name = "why-fig3-inverted-double-pendulum-ppo2"
    for collapses, verdicts in ((True, ["inconclusive", "fails"]), (False, ["inconclusive"] * 2)):
        differences = {measure: [] for measure in MEASURES}
        claims, notes = investigations(_Fig3Runs(True, collapses), differences)
        claims = [c for c in claims if name in c.claim]
        assert [c.verdict for c in claims] == verdicts
        assert claims[0].claim.startswith(f"inverted-double-pendulum, γ=0.99, in {name}: ")
        assert claims[0].seeds == list(range(0, 10_000, 1000))
        assert [n for n in notes if name in n and "Judged as claims of their own" in n]
        assert all(len(rows) == 1 for rows in differences.values())
    _, notes = investigations(_Fig3Runs(False, True), {measure: [] for measure in MEASURES})
    assert [n for n in notes if f"Not run yet: `tl campaign run {name}`" in n]

"""The demo agents: the seed nearest the median of the claim's measure, said as such, and
playable at once from a store under the campaign's run key."""

from __future__ import annotations

import numpy as np

from tl_core.campaign.demos import import_demos, pick
from tl_core.campaign.results import CampaignResults
from tl_core.runs.store import RunStore


def test_the_demo_is_the_seed_nearest_the_median_of_the_claims_measure():
    results = CampaignResults()
    demo = pick(results, "fig5-photo-finish", "gamma0.99", "ta")
    assert demo is not None and demo.measure == "mean final x (m)" and demo.seeds == 10
    values = {
        run.seed: run.evaluation["mean_final_x"]
        for run in results.runs.values()
        if (run.experiment, run.variant, run.agent) == ("fig5-photo-finish", "gamma0.99", "ta")
    }
    median = np.median(list(values.values()))
    nearest = min(abs(v - median) for v in values.values())
    assert demo.median == median and abs(values[demo.seed] - median) == nearest
    assert demo.seed == min(s for s, v in values.items() if abs(v - median) == nearest)
    assert demo.rank == 1 + sum(v > values[demo.seed] for v in values.values())
    assert f"seed {demo.seed}" in demo.describe() and "of 10" in demo.describe()
    assert pick(results, "fig5-photo-finish", "no-such-variant", "ta") is None


def test_an_imported_demo_is_a_finished_run_under_its_campaign_key(tmp_path):
    results = CampaignResults()
    demo = pick(results, "fig5-photo-finish", "gamma0.99", "standard")
    store = RunStore(tmp_path / "runs.sqlite")
    assert import_demos(store, [demo], results) == [demo.run_key]
    assert import_demos(store, [demo], results) == []  # once
    run = store.find_reusable(demo.run_key)
    assert run["status"] == "done" and run["seed"] == demo.seed
    assert len(store.curve(run["id"])) == len(results.get(demo.run_key).curve)
    _, arrays = store.latest_snapshot(run["id"])
    assert arrays
    store.delete(run["id"])
    assert demo.policy.is_file()  # the shipped policy stays

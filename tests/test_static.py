"""The shipped checkpoints: they reload, re-measure as the manifest says, and show the paper's
effects; imported into a store they are the runs their presets would train."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from tl_core import shipped
from tl_core.runs.store import RunStore


def manifest_entries() -> dict[str, dict]:
    return {entry["name"]: entry for entry in shipped.load_manifest()["artifacts"]}


def test_static_is_small_and_every_artifact_is_described():
    total = sum(path.stat().st_size for path in shipped.STATIC_DIR.rglob("*") if path.is_file())
    assert total <= 30e6
    entries = manifest_entries()
    assert set(entries) == {a.name for a in shipped.ARTIFACTS} | {
        c.name for c in shipped.CURVE_SETS
    }
    for entry in entries.values():
        commands = entry.get("commands") or [entry["command"]]
        assert all(c.startswith("tl train ") for c in commands) and entry["code_version"]["ppo"]
        assert (shipped.STATIC_DIR / entry["path"]).is_file()
        if entry["kind"] == "checkpoint":
            assert entry["seed"] == 0 and entry["steps"] > 0
            assert entry["metric"]["name"] and entry["metric"]["tolerance"] > 0


def test_tl_static_verify_quick_remeasures_every_checkpoint():
    completed = subprocess.run(
        [sys.executable, "-m", "tl_core.cli", "static", "verify", "--quick", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr
    results = json.loads(completed.stdout)
    checkpoints = [a.name for a in shipped.ARTIFACTS]
    campaign = [r for r in results if r["name"].startswith("campaign/")]
    assert sorted(r["name"] for r in results if r not in campaign) == sorted(checkpoints)
    assert campaign  # the committed evaluations are re-measured too
    assert all(r["ok"] and r["measured"] is not None for r in results)


def test_the_shipped_pairs_show_the_papers_effects():
    """Measured as the manifest records them (and as verify re-measures them)."""
    value = {
        name: entry["metric"]["value"]
        for name, entry in manifest_entries().items()
        if entry["kind"] == "checkpoint"
    }
    # Fig. 5: at T=300 the time-aware hopper lunges for distance; the standard one does not.
    assert value["photo-finish-ta"] > 1.5 * value["photo-finish-standard"]
    # Fig. 6: trained on short episodes, PEB keeps hopping far past them; standard falls.
    assert value["peb-hopper-peb"] > 3 * value["peb-hopper-standard"]
    assert value["cube-pusher-peb"] > 1.5 * value["cube-pusher-standard"]
    # Fig. 2: the time-aware agent's choices follow the optimal time-dependent policy.
    assert value["queue-of-cars-ta"] > 0.9 > value["queue-of-cars-standard"]


def test_a_damaged_checkpoint_fails_verify_naming_it(tmp_path):
    copy = tmp_path / "static"
    shutil.copytree(shipped.STATIC_DIR, copy)
    damaged = copy / "checkpoints" / "photo-finish-ta.pt"
    damaged.write_bytes(damaged.read_bytes()[:500])
    results = {r["name"]: r for r in shipped.verify(copy, quick=True, names=["photo-finish-ta"])}
    assert not results["photo-finish-ta"]["ok"]
    assert str(damaged) in results["photo-finish-ta"]["error"]


def test_imported_runs_are_the_runs_their_presets_would_train(tmp_path):
    store = RunStore(tmp_path / "runs.sqlite")
    imported = shipped.import_into(store)
    assert sorted(imported) == sorted(a.name for a in shipped.ARTIFACTS)
    assert shipped.import_into(store) == []  # the second time, nothing new
    for artifact in shipped.ARTIFACTS:
        spec = shipped.artifact_spec(artifact)
        run = store.find_reusable(spec.key)
        assert run is not None and run["status"] == "done" and run["config"] == spec.config
    store.close()


def test_deleting_an_imported_run_keeps_the_shipped_file(tmp_path):
    store = RunStore(tmp_path / "runs.sqlite")
    shipped.import_into(store)
    artifact = shipped.ARTIFACTS[0]
    run = store.find_reusable(shipped.artifact_spec(artifact).key)
    shipped_file = shipped.STATIC_DIR / manifest_entries()[artifact.name]["path"]
    before = shipped_file.read_bytes()
    assert store.delete(run["id"])
    assert store.find_reusable(shipped.artifact_spec(artifact).key) is None
    assert shipped_file.read_bytes() == before
    store.close()


@pytest.mark.parametrize("name", ["mujoco-ta-hopper-gamma0.99", "mujoco-ta-hopper-gamma1"])
def test_the_precomputed_curves_have_both_agents(name):
    curves = json.loads((shipped.STATIC_DIR / manifest_entries()[name]["path"]).read_text())
    assert sorted(run["agent"] for run in curves["runs"]) == ["standard", "ta"]
    for run in curves["runs"]:
        steps = [point["step"] for point in run["curve"]]
        assert steps == sorted(steps) and steps[-1] >= 1_000_000
        assert run["metrics"]["eval_time_limit"] == 1000


def test_every_manifest_entry_resolves_to_a_run_a_view_asks_for(tmp_path):
    """The views ask for (preset, agent, seed 0) with the preset's settings: the manifest's
    keys are those runs' keys under today's code, and importing makes each one a done run."""
    from app.views import VIEWS, load_view
    from app.views.queue_of_cars import LEARNERS  # its menu picks the tabular or PPO learner

    view_presets = {getattr(load_view(view_id), "preset", None) for view_id in VIEWS}
    view_presets |= set(LEARNERS.values())
    store = RunStore(tmp_path / "runs.sqlite")
    shipped.import_into(store)
    by_name = {a.name: a for a in shipped.ARTIFACTS}
    for entry in shipped.load_manifest()["artifacts"]:
        if entry["kind"] == "curves":
            specs = {
                (s.agent, s.seed): s.key
                for s in shipped._curve_specs(
                    next(c for c in shipped.CURVE_SETS if c.name == entry["name"])
                )
            }
            curves = json.loads((shipped.STATIC_DIR / entry["path"]).read_text())
            assert all(specs[(r["agent"], r["seed"])] == r["run_key"] for r in curves["runs"])
            continue
        artifact = by_name[entry["name"]]
        assert artifact.preset in view_presets
        spec = shipped.artifact_spec(artifact)
        assert entry["run_key"] == spec.key, entry["name"]
        run = store.find_reusable(spec.key)
        assert run is not None and run["status"] == "done"
        assert store.latest_snapshot(run["id"]) is not None  # what the view plays
    store.close()


def test_verify_remeasures_the_campaigns_evaluations_and_names_one_that_drifted(tmp_path):
    """The committed Fig. 5 evaluations come back from their policies; a number changed in
    the variant's JSON fails, by name, and the others still pass."""
    from tl_core.campaign import verify
    from tl_core.campaign.results import CAMPAIGN_DIR

    source = CAMPAIGN_DIR / "fig5-photo-finish"
    copy = tmp_path / "campaign" / "fig5-photo-finish"
    shutil.copytree(source / "policies" / "gamma0.99", copy / "policies" / "gamma0.99")
    result = json.loads((source / "gamma0.99.json").read_text())
    result["runs"] = result["runs"][:2]
    assert all("evaluation" in run for run in result["runs"])
    result["runs"][1]["evaluation"]["episodes"][0]["final_x"] += 1.0  # as if it had drifted
    (copy / "gamma0.99.json").write_text(json.dumps(result))
    checks = verify.verify(tmp_path / "campaign", quick=True)
    failed = [c for c in checks if not c["ok"]]
    run = result["runs"][1]
    assert [(c["name"], c["metric"]) for c in failed] == [
        (
            f"campaign/fig5-photo-finish/gamma0.99:{run['agent']}-seed{run['seed']}",
            "episode 1 final x",
        )
    ]
    # per run: its final return, and each of the first episodes' end step and final x
    assert len(checks) == 2 * (1 + 2 * verify.QUICK_EPISODES)
    assert {c["metric"] for c in checks if c["ok"]} >= {"final return", "episode 1 end step"}

"""Carrying an unfinished campaign to a fresh checkout: `pack` copies its runs out of one
store, `unpack` puts them into another, and the campaign goes on from there: the runs
resume as groups from the packed step, finished runs are not trained again, and the
written variant names the steps its runs went on from."""

from __future__ import annotations

import json
import subprocess
import sys
import time

from tl_core.campaign import progress, runner
from tl_core.campaign.experiments import Experiment, Variant
from tl_core.runs import RunManager
from tl_core.runs.store import RunStore

SHORT = ("eval_every=512", "rollout_steps=512", "curve_eval_episodes=1", "eval_episodes=1")
EXPERIMENT = Experiment(
    "tiny-pendulum", "Fig. 4", "inverted-pendulum-values", ("ta", "standard"),
    (Variant("longer", ("steps=6144", *SHORT)),), "a test's budget", seeds=(0, 1000),
)  # fmt: skip


def test_a_packed_campaign_goes_on_in_a_new_store_from_where_it_was(tmp_path):
    out, folder = tmp_path / "campaign", tmp_path / "campaign-progress"
    [item] = runner.states(out, [EXPERIMENT])
    standard = [spec for spec in item.specs if spec.agent == "standard"]
    time_aware = [spec for spec in item.specs if spec.agent == "ta"]
    first = RunManager(tmp_path / "first.sqlite", workers=2)
    finished = [s.run_id for s in first.submit(standard)]
    assert set(first.wait(finished).values()) == {"done"}
    interrupted = [s.run_id for s in first.submit(time_aware)]
    deadline = time.monotonic() + 120
    while not all(first.store.checkpoints(r) for r in interrupted):
        assert time.monotonic() < deadline, "no checkpoints"
        time.sleep(0.05)
    first.close()  # as a killed campaign: the ta runs are failed, their checkpoints stay

    store = RunStore(tmp_path / "first.sqlite")
    [packed] = progress.pack(store, [item], folder)
    store.close()
    assert (packed.runs, packed.finished) == (4, 2)
    written = json.loads(progress.progress_path(folder, item).read_text())
    by_agent = {a: [e for e in written["runs"] if e["agent"] == a] for a in ("ta", "standard")}
    [step] = {e["step"] for e in by_agent["ta"]}  # one group: one step
    assert 0 < step < 6144 and {e["step"] for e in by_agent["standard"]} == {6144}
    for entry in written["runs"]:
        assert (folder / "tiny-pendulum" / "longer" / entry["checkpoint"]).is_file()
        assert entry["curve"][-1]["step"] == entry["step"]

    # packing from a store that holds less (a fresh one) keeps what the folder has
    empty = RunStore(tmp_path / "empty.sqlite")
    progress.pack(empty, [item], folder)
    empty.close()
    assert json.loads(progress.progress_path(folder, item).read_text())["runs"] == written["runs"]

    said: list[str] = []
    with RunManager(tmp_path / "second.sqlite", workers=2) as manager:
        said += progress.unpack(manager.store, [item], folder)
        assert progress.unpack(manager.store, [item], folder) == []  # once only
        [path] = runner.run(manager, [EXPERIMENT], out, said.append)
    assert "tiny-pendulum/longer: 4 runs carried over" in said
    assert f"tiny-pendulum/longer: 2 ta runs go on from step {step:,}" in said
    result = json.loads(path.read_text())
    for entry in result["runs"]:
        assert entry["curve"]["step"] == list(range(512, 6145, 512))
        assert entry["metrics"]["steps"] == 6144
        assert entry.get("resumed_at") == ([step] if entry["agent"] == "ta" else None)
    packed_standard = {e["seed"]: e["curve"] for e in by_agent["standard"]}
    for entry in (e for e in result["runs"] if e["agent"] == "standard"):  # not trained again
        returns = [p["return"] for p in packed_standard[entry["seed"]]]
        assert entry["curve"]["return"] == returns

    # once the variant is written, packing drops its folder
    [done] = runner.states(out, [EXPERIMENT])
    store = RunStore(tmp_path / "second.sqlite")
    assert progress.pack(store, [done], folder) == []
    store.close()
    assert not (folder / "tiny-pendulum" / "longer").exists()


def tl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tl_core.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_campaign_status_counts_packed_steps_and_pack_rejects_a_missing_store(tmp_path):
    from tl_core.campaign.experiments import BY_NAME

    experiment = BY_NAME["fig5-photo-finish"]
    variant = next(v for v in experiment.variants if v.name == "gamma1")
    [item] = [s for s in runner.states(tmp_path, [experiment]) if s.variant is variant]
    spec = item.specs[0]
    entry = {"agent": spec.agent, "seed": spec.seed, "run_key": spec.key, "step": 1_000_000,
             "checkpoint": "x.pt", "curve": [], "status": "unfinished"}  # fmt: skip
    stale = dict(entry, run_key="0" * 24)  # other code's run: not counted
    path = progress.progress_path(tmp_path / "progress", item)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"format": progress.PROGRESS_FORMAT, "runs": [entry, stale]}))
    status = tl(
        "campaign", "status", "fig5-photo-finish", "--out", str(tmp_path),
        "--progress", str(tmp_path / "progress"), "--json",
    )  # fmt: skip
    assert status.returncode == 0, status.stderr
    report = json.loads(status.stdout)
    assert [v["packed_steps"] for v in report["variants"]] == [0, 1_000_000]
    assert report["steps_left"] == 79_000_000
    missing = tl("campaign", "pack", "--store", str(tmp_path / "nothing.sqlite"))
    assert missing.returncode == 2 and "no run store at" in missing.stderr
    path.write_text(json.dumps({"format": "something else", "runs": []}))
    broken = tl(
        "campaign", "status", "--out", str(tmp_path), "--progress", str(tmp_path / "progress")
    )
    assert broken.returncode == 2 and "is not campaign progress" in broken.stderr

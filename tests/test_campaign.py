"""The campaign: what it writes for a finished variant, that it skips it afterwards, that a
change of the runs makes it stale, and its command's answers to bad input."""

from __future__ import annotations

import dataclasses
import json
import sqlite3
import subprocess
import sys
import time

import pytest

from tl_core.campaign import runner
from tl_core.campaign.experiments import EXPERIMENTS, Experiment, Variant
from tl_core.checkpoints import load_checkpoint
from tl_core.presets import PAPER_SEEDS
from tl_core.runs import RunManager
from tl_core.runs.store import FINAL_STATUSES

TINY = Experiment(
    "tiny-pendulum",
    "Fig. 4",
    "inverted-pendulum-values",
    ("ta", "standard"),
    (
        Variant(
            "short",
            (
                "steps=1024",
                "eval_every=512",
                "rollout_steps=512",
                "curve_eval_episodes=1",
                "eval_episodes=1",
            ),
        ),
    ),
    "a test's budget",
    seeds=(0, 1000),
)


def test_a_finished_variant_is_written_once_with_each_seeds_numbers(tmp_path):
    out, said = tmp_path / "campaign", []
    with RunManager(tmp_path / "runs.sqlite", workers=2) as manager:
        [path] = runner.run(manager, [TINY], out, said.append)
        result = json.loads(path.read_text())
        assert path == out / "tiny-pendulum" / "short.json"
        assert sorted((r["agent"], r["seed"]) for r in result["runs"]) == [
            ("standard", 0),
            ("standard", 1000),
            ("ta", 0),
            ("ta", 1000),
        ]
        specs = {(s.agent, s.seed): s for s in runner.variant_specs(TINY, TINY.variants[0])}
        for entry in result["runs"]:
            spec = specs[(entry["agent"], entry["seed"])]
            assert entry["run_key"] == spec.key
            assert entry["curve"]["step"] == [512, 1024]
            assert entry["metrics"]["steps"] == 1024 and entry["metrics"]["group_size"] == 2
            policy = load_checkpoint(out / entry["policy"])
            assert policy["config"] == spec.config and policy["seed"] == entry["seed"]
        assert result["code_version"]["ppo"] and result["budget"] == "a test's budget"
        # a second call trains nothing and writes nothing
        said.clear()
        assert runner.run(manager, [TINY], out, said.append) == []
        assert said == ["tiny-pendulum/short: done, skipped"]
    [state] = runner.states(out, [TINY])
    assert state.state == "done"
    result["runs"][0]["run_key"] = "0" * 24  # as if other code had made it
    path.write_text(json.dumps(result))
    assert runner.states(out, [TINY])[0].state == "stale"


def test_a_variant_that_ends_first_is_written_first_whatever_the_order(tmp_path):
    """Queued behind a long variant, a short one is written as soon as its runs end, not
    when the long one's do: its results are in static/, ready to commit, while the long one
    trains on. (The long one is cancelled once the short one is written, so the order does
    not hang on how fast the machine is; a runner that waited on it would write it first.)"""

    def one_run(name: str, steps: int) -> Experiment:
        variant = Variant(
            "only",
            (f"steps={steps}", "eval_every=512", "rollout_steps=512", "curve_eval_episodes=1",
             "eval_episodes=1"),
        )  # fmt: skip
        return Experiment(name, "Fig. 4", "inverted-pendulum-values", ("standard",), (variant,),
                          "a test's budget", seeds=(0,))  # fmt: skip

    long, short = one_run("tiny-long", 100_000), one_run("tiny-short", 1024)
    out, said, written_when = tmp_path / "campaign", [], {}

    with RunManager(tmp_path / "runs.sqlite", workers=2) as manager:

        def say(line: str) -> None:
            said.append(line)
            if "written to" in line:
                written_when[line.split("/")[0]] = {
                    name: (out / name / "only.json").exists()
                    for name in ("tiny-long", "tiny-short")
                }
                for run in manager.runs():
                    if run["status"] not in FINAL_STATUSES:
                        manager.cancel(run["id"])

        paths = runner.run(manager, [long, short], out, say)
        statuses = sorted(run["status"] for run in manager.runs())
    assert paths == [out / "tiny-short" / "only.json"]
    assert written_when == {"tiny-short": {"tiny-long": False, "tiny-short": True}}
    assert statuses == ["cancelled", "done"]
    assert any(line.startswith("tiny-long/only: 1 runs did not finish") for line in said)


def test_the_campaign_is_the_papers_programme():
    names = [e.name for e in EXPERIMENTS]
    # the headline demos first, with the two cheap figures (minutes) between them
    assert names[:4] == [
        "fig5-photo-finish",
        "fig4-inverted-pendulum",
        "fig2-queue-of-cars",
        "fig6-hopper",
    ]
    assert len(set(names)) == len(names)
    assert {e.name for e in EXPERIMENTS if e.name.startswith("fig3-")} == {
        f"fig3-{task}"
        for task in (
            "inverted-pendulum",
            "inverted-double-pendulum",
            "reacher",
            "hopper",
            "walker2d",
            "halfcheetah",
            "swimmer",
            "ant",
            "humanoid",
        )
    }
    # the paper's seeds for every PPO task; Fig. 7 averages its own 30 seeds, 0..29
    assert all(e.seeds == PAPER_SEEDS for e in EXPERIMENTS if e.name != "fig7-replay")
    assert next(e for e in EXPERIMENTS if e.name == "fig7-replay").seeds == tuple(range(30))
    assert {e.figure for e in EXPERIMENTS} == {f"Fig. {n}" for n in range(1, 8)} | {"section 2.1"}
    photo_finish = EXPERIMENTS[0]
    specs = [s for v in photo_finish.variants for s in runner.variant_specs(photo_finish, v)]
    assert {(s.config["gamma"], s.config["time_limit"], s.config["steps"]) for s in specs} == {
        (0.99, 300, 2_000_000),
        (1.0, 300, 2_000_000),
    }


def tl(*args):
    return subprocess.run(
        [sys.executable, "-m", "tl_core.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_campaign_status_estimates_and_rejects_unknown_experiments(tmp_path):
    status = tl("campaign", "status", "fig5-photo-finish", "--out", str(tmp_path), "--json")
    assert status.returncode == 0, status.stderr
    report = json.loads(status.stdout)
    assert [v["state"] for v in report["variants"]] == ["missing", "missing"]
    assert report["steps_left"] == 80_000_000 and report["hours"] > 0
    unknown = tl("campaign", "run", "fig99", "--out", str(tmp_path))
    assert unknown.returncode == 2 and "unknown experiment 'fig99'" in unknown.stderr
    workers = tl("campaign", "status", "--workers", "0", "--out", str(tmp_path))
    assert workers.returncode == 2 and "--workers" in workers.stderr


def test_an_interrupted_variant_goes_on_from_its_checkpoints_as_groups(tmp_path):
    others = tuple(o for o in TINY.variants[0].overrides if not o.startswith("steps="))
    longer = Variant("longer", ("steps=8192", *others))
    experiment = Experiment(
        "tiny-pendulum", "Fig. 4", TINY.preset, TINY.agents, (longer,), "a test's budget",
        seeds=(0, 1000),
    )  # fmt: skip
    out, said = tmp_path / "campaign", []
    first = RunManager(tmp_path / "runs.sqlite", workers=2)
    [item] = runner.states(out, [experiment])
    run_ids = runner.start(first, item, said.append)
    deadline = time.monotonic() + 120
    while not all(first.get(r)["checkpoint"] for r in run_ids):
        assert time.monotonic() < deadline, "no checkpoints"
        time.sleep(0.1)
    first.close()  # as a killed campaign: the runs are failed, their checkpoints stay
    statuses = [first_status(tmp_path, r) for r in run_ids]
    assert statuses == ["failed"] * 4, statuses
    with RunManager(tmp_path / "runs.sqlite", workers=2) as manager:
        [path] = runner.run(manager, [experiment], out, said.append)
    assert any("go on from step" in line for line in said), said
    result = json.loads(path.read_text())
    assert sorted(r["seed"] for r in result["runs"]) == [0, 0, 1000, 1000]
    for entry in result["runs"]:
        assert entry["curve"]["step"] == list(range(512, 8193, 512))
        assert entry["metrics"]["steps"] == 8192


def first_status(tmp_path, run_id):
    from tl_core.runs.store import RunStore

    store = RunStore(tmp_path / "runs.sqlite")
    try:
        return store.get(run_id)["status"]
    finally:
        store.close()


TINY_TABLES = Experiment(
    "tiny-two-goal",
    "Fig. 1",
    "two-goal-gridworld",
    ("standard", "ta"),
    (Variant("short", ("steps=40",)), Variant("shorter", ("steps=20",))),
    "a test's budget",
    seeds=(0, 1000),
)
TINY_HOPPER = Experiment(
    "tiny-photo-finish",
    "Fig. 5",
    "hopper-photo-finish",
    ("ta",),
    (
        Variant(
            "short",
            ("steps=512", "eval_every=512", "rollout_steps=512", "curve_eval_episodes=1"),
        ),
    ),
    "a test's budget",
    seeds=(0, 1000),
    measure="photo-finish",
)


def test_tabular_variants_ship_their_tables_apart_and_read_back_by_run_key(tmp_path):
    from tl_core.campaign.results import CampaignResults

    out = tmp_path / "campaign"
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        paths = runner.run(manager, [TINY_TABLES], out, lambda line: None)
        assert [p.name for p in paths] == ["short.json", "shorter.json"]
        committed = CampaignResults(out)
        for variant in TINY_TABLES.variants:
            for spec in runner.variant_specs(TINY_TABLES, variant):
                run = committed.get(spec.key)
                assert run is not None and run.variant == variant.name
                _, arrays = manager.latest_snapshot(manager.store.latest(spec.key)["id"])
                assert (run.table() == arrays["q"]).all()
        # two variants of one agent and seed are two files, not one overwritten
        tables = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.npy"))
        assert len(tables) == 8 and "tiny-two-goal/tables/shorter/ta-seed1000.npy" in tables


def test_a_measured_experiment_stores_each_policys_evaluation_and_measures_what_lacks_one(
    tmp_path,
):
    out = tmp_path / "campaign"
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        [path] = runner.run(manager, [TINY_HOPPER], out, lambda line: None)
    result = json.loads(path.read_text())
    for entry in result["runs"]:
        record = entry["evaluation"]
        assert len(record["episodes"]) == 10 and record["time_limit"] == 300
        assert all(e["end_step"] <= 300 for e in record["episodes"])
        assert record["photo_finish"] in (True, False)
    # a variant written without its evaluations is "unmeasured" and measured, not retrained
    first = [entry.pop("evaluation") for entry in result["runs"]]
    path.write_text(json.dumps(result))
    assert runner.states(out, [TINY_HOPPER])[0].state == "unmeasured"
    with RunManager(tmp_path / "other.sqlite", workers=1) as manager:
        said: list[str] = []
        runner.run(manager, [TINY_HOPPER], out, said.append)
        assert manager.store.list() == []  # nothing trained
    assert runner.states(out, [TINY_HOPPER])[0].state == "done"
    # the same numbers again: the evaluation episodes' seeds are fixed
    assert [e["evaluation"] for e in json.loads(path.read_text())["runs"]] == first
    assert said[0] == "tiny-photo-finish/short: measuring (photo-finish)"
    # measured on two processes at once, each policy gets the same evaluation
    result = json.loads(path.read_text())
    for entry in result["runs"]:
        del entry["evaluation"]
    path.write_text(json.dumps(result))
    [item] = runner.states(out, [TINY_HOPPER])
    assert runner.measure_variant(item, out, workers=2) == path
    assert [e["evaluation"] for e in json.loads(path.read_text())["runs"]] == first


def test_of_several_interrupted_runs_of_one_key_the_campaign_resumes_the_furthest(tmp_path):
    """A campaign that once failed to resume (and trained its runs again from the start)
    leaves two interrupted runs per key: the next one goes on from the one that got
    furthest, not from the newest."""
    others = tuple(o for o in TINY.variants[0].overrides if not o.startswith("steps="))
    experiment = Experiment(
        "tiny-pendulum", "Fig. 4", TINY.preset, ("standard",),
        (Variant("longer", ("steps=8192", *others)),), "a test's budget", seeds=(0,),
    )  # fmt: skip
    [item] = runner.states(tmp_path / "campaign", [experiment])

    def interrupt_after(step: int) -> str:
        """A new run of the variant's one key (force: even if one is stored), interrupted
        once it has a checkpoint at `step` or later."""
        manager = RunManager(tmp_path / "runs.sqlite", workers=1)
        [run_id] = [s.run_id for s in manager.submit(list(item.specs), force=True)]
        deadline = time.monotonic() + 120
        while manager.get(run_id)["step"] < step or not manager.get(run_id)["checkpoint"]:
            assert time.monotonic() < deadline, "no progress"
            time.sleep(0.05)
        manager.close()
        return run_id

    furthest = interrupt_after(2048)
    newest = interrupt_after(512)  # started again from scratch, interrupted sooner
    assert furthest != newest
    said: list[str] = []
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        assert runner.start(manager, item, said.append) == [furthest]
    [line] = [line for line in said if "go on from step" in line]
    assert int(line.rsplit(" ", 1)[1].replace(",", "")) > 512  # not the newest run's


def test_members_interrupted_one_checkpoint_apart_go_on_as_one_group(tmp_path):
    """A campaign killed while a group's members were writing their checkpoints leaves them
    one update apart: they go on together from the latest step both kept, not as two groups
    for the rest of their training."""
    others = tuple(o for o in TINY.variants[0].overrides if not o.startswith("steps="))
    experiment = Experiment(
        "tiny-pendulum", "Fig. 4", TINY.preset, ("standard",),
        (Variant("longer", ("steps=8192", *others)),), "a test's budget", seeds=(0, 1000),
    )  # fmt: skip
    [item] = runner.states(tmp_path / "campaign", [experiment])
    first = RunManager(tmp_path / "runs.sqlite", workers=1)
    ids = runner.start(first, item)
    deadline = time.monotonic() + 120
    while not all(len(first.store.checkpoints(r)) == 2 for r in ids):
        assert time.monotonic() < deadline, "no second checkpoints"
        time.sleep(0.05)
    first.close()
    from tl_core.runs.store import RunStore

    store = RunStore(tmp_path / "runs.sqlite")
    kept = {r: store.checkpoints(r) for r in ids}
    store.close()
    behind, ahead = ids
    assert set(kept[behind]) == set(kept[ahead])  # a group checkpoints together
    older, newest = sorted(kept[behind])
    with sqlite3.connect(tmp_path / "runs.sqlite") as db:  # as if killed before it wrote it
        db.execute("DELETE FROM checkpoints WHERE run_id=? AND step=?", (behind, newest))
        db.execute("UPDATE runs SET checkpoint=? WHERE id=?", (kept[behind][older], behind))
    said: list[str] = []
    with RunManager(tmp_path / "runs.sqlite", workers=1) as manager:
        [path] = runner.run(manager, [experiment], tmp_path / "campaign", said.append)
    resumed = [line for line in said if "go on from step" in line]
    assert resumed == [f"tiny-pendulum/longer: 2 standard runs go on from step {older:,}"]
    for entry in json.loads(path.read_text())["runs"]:
        assert entry["curve"]["step"] == list(range(512, 8193, 512))


def test_a_store_opened_by_a_relative_path_records_absolute_checkpoint_paths(tmp_path, monkeypatch):
    from tl_core.runs.store import RunStore

    monkeypatch.chdir(tmp_path)
    store = RunStore("runs.sqlite")
    assert store.path.is_absolute() and store.checkpoint_dir("x").is_absolute()


@pytest.mark.parametrize(
    ("name", "changed"),
    [
        ("why-fig5-ppo2", {"anneal_learning_rate", "clip_value_loss", "normalize_rewards"}),
        ("why-fig5-reward-scaling", {"normalize_rewards"}),
        ("why-fig5-lr-annealing", {"anneal_learning_rate"}),
        ("why-fig5-value-clipping", {"clip_value_loss"}),
        ("why-fig5-v1-alive-bonus", {"termination_bonus"}),
        ("why-fig5-budget", {"steps"}),
        ("why-fig5-lambda0.99", {"gae_lambda"}),
    ],
)
def test_each_fig5_investigation_changes_one_thing_of_its_time_aware_runs(name, changed):
    from tl_core.campaign.experiments import BY_NAME, INVESTIGATIONS

    assert not {e.name for e in INVESTIGATIONS} & {e.name for e in EXPERIMENTS}
    why, paper = BY_NAME[name], BY_NAME["fig5-photo-finish"]
    [variant] = why.variants
    base = {
        (s.agent, s.seed): s
        for s in runner.variant_specs(paper, paper.variants[0])
        if s.config["gamma"] == 0.99
    }
    asked = runner.variant_specs(why, variant)
    assert [(s.agent, s.seed) for s in asked] == [("ta", seed) for seed in PAPER_SEEDS[:5]]
    for spec in asked:
        before = base[spec.agent, spec.seed].config
        assert {k for k in spec.config if spec.config[k] != before.get(k)} == changed


def test_the_ten_seed_ppo2_investigation_is_fig5_at_gamma099_with_ppo2_and_reuses_its_runs():
    """why-fig5-ppo2-ten-seeds: Fig. 5's γ=0.99 runs, both agents, all ten seeds, with ppo2's
    three details; its first five TA runs are why-fig5-ppo2's (the same run keys)."""
    from tl_core.campaign.experiments import BY_NAME

    why, paper = BY_NAME["why-fig5-ppo2-ten-seeds"], BY_NAME["fig5-photo-finish"]
    base = {
        (s.agent, s.seed): s.config
        for s in runner.variant_specs(paper, paper.variants[0])
        if s.config["gamma"] == 0.99
    }
    asked = runner.variant_specs(why, why.variants[0])
    assert {(s.agent, s.seed) for s in asked} == set(base)
    for spec in asked:
        before = base[spec.agent, spec.seed]
        assert {k for k in spec.config if spec.config[k] != before.get(k)} == {
            "anneal_learning_rate",
            "clip_value_loss",
            "normalize_rewards",
        }
    five = BY_NAME["why-fig5-ppo2"]
    shared = {s.key for s in runner.variant_specs(five, five.variants[0])}
    assert shared == {s.key for s in asked if s.agent == "ta" and s.seed in PAPER_SEEDS[:5]}


@pytest.mark.parametrize(
    ("name", "changed"),
    [
        ("why-fig6-ppo2", {"anneal_learning_rate", "clip_value_loss", "normalize_rewards"}),
        ("why-fig6-gamma0.999", {"gamma"}),
        ("why-fig6-v1-alive-bonus", {"termination_bonus"}),
    ],
)
def test_each_fig6_investigation_changes_one_thing_of_its_peb_runs(name, changed):
    from tl_core.campaign.experiments import BY_NAME

    why, paper = BY_NAME[name], BY_NAME["fig6-hopper"]
    [variant] = why.variants
    base = {(s.agent, s.seed): s for s in runner.variant_specs(paper, paper.variants[0])}
    asked = runner.variant_specs(why, variant)
    assert [(s.agent, s.seed) for s in asked] == [("peb", seed) for seed in PAPER_SEEDS[:5]]
    for spec in asked:
        before = base[spec.agent, spec.seed].config
        assert {k for k in spec.config if spec.config[k] != before.get(k)} == changed


def test_the_sampled_action_investigation_is_fig6s_own_runs():
    from tl_core.campaign.experiments import BY_NAME

    why, paper = BY_NAME["why-fig6-sampled"], BY_NAME["fig6-hopper"]
    keys = {s.key for s in runner.variant_specs(paper, paper.variants[0])}
    assert {s.key for s in runner.variant_specs(why, why.variants[0])} == keys
    assert why.measure == "survival-sampled"


def test_status_counts_a_run_two_variants_share_once(tmp_path):
    status = tl(
        "campaign", "status", "fig6-hopper", "why-fig6-sampled", "--out", str(tmp_path), "--json"
    )
    assert status.returncode == 0, status.stderr
    report = json.loads(status.stdout)
    rows = {v["variant"]: v for v in report["variants"]}
    assert rows["why-fig6-sampled/T200-sampled"]["steps"] == 0
    assert rows["why-fig6-sampled/T200-sampled"]["runs_of"] == "fig6-hopper/T200"
    assert rows["fig6-hopper/T200"]["runs_of"] is None
    assert report["steps_left"] == sum(v["steps"] for v in rows.values()) == 150_000_000
    # with Fig. 6's runs written, the investigation that measures them has nothing to train
    from tl_core.campaign.experiments import BY_NAME

    paper, why = BY_NAME["fig6-hopper"], BY_NAME["why-fig6-sampled"]
    written = [
        dataclasses.replace(state, state="done") for state in runner.states(tmp_path, [paper])
    ]
    [missing] = runner.states(tmp_path, [why])
    assert runner.estimate([missing], tmp_path, 2, written)["steps_left"] == 0


def test_investigations_run_by_name_only():
    status = tl("campaign", "status", "why-fig5-ppo2", "--json")
    assert status.returncode == 0, status.stderr
    assert [v["variant"] for v in json.loads(status.stdout)["variants"]] == [
        "why-fig5-ppo2/gamma0.99-ppo2"
    ]


def test_each_investigation_is_listed_under_the_figure_its_name_says():
    """The report finds a figure's investigations by their `figure` field: a why-fig6-...
    filed under Fig. 5 would be judged by the wrong figure's rule."""
    from tl_core.campaign.experiments import INVESTIGATIONS, investigations_of

    for experiment in INVESTIGATIONS:
        number = experiment.name.removeprefix("why-fig").split("-")[0]
        assert experiment.figure == f"Fig. {number}", experiment.name
    assert {e.name for e in investigations_of("Fig. 3")} == {
        "why-fig3-inverted-double-pendulum-ppo2"
    }


def test_an_experiment_that_measures_shipped_runs_again_reads_their_policy_files(tmp_path):
    """An investigation made of another experiment's runs (the same run keys, e.g.
    why-fig6-sampled of Fig. 6) trains nothing and ships no second copy of their policies."""
    again = Experiment(
        "tiny-again", "Fig. 4", TINY.preset, TINY.agents, TINY.variants, "same", TINY.seeds
    )
    out = tmp_path / "campaign"
    with RunManager(tmp_path / "runs.sqlite", workers=2) as manager:
        [first] = runner.run(manager, [TINY], out, lambda line: None)
        trained = len(manager.store.list())
        [second] = runner.run(manager, [again], out, lambda line: None)
        assert len(manager.store.list()) == trained  # nothing trained again
    policies = {r["run_key"]: r["policy"] for r in json.loads(first.read_text())["runs"]}
    assert {r["run_key"]: r["policy"] for r in json.loads(second.read_text())["runs"]} == policies
    assert not (out / "tiny-again" / "policies").exists()


def test_a_run_measured_by_an_investigation_stays_its_experiments_by_run_key(tmp_path):
    from tl_core.campaign.results import CampaignResults

    def write(experiment: str, variant: str, actions: str) -> None:
        folder = tmp_path / experiment
        folder.mkdir()
        entry = {"agent": "peb", "seed": 0, "run_key": "k" * 24, "metrics": {}, "curve": {}}
        result = {"experiment": experiment, "variant": variant, "runs": [entry]}
        entry["evaluation"] = {"actions": actions}
        (folder / f"{variant}.json").write_text(json.dumps(result))

    write("why-fig6-sampled", "T200-sampled", "sampled")
    write("fig6-hopper", "T200", "mean")
    results = CampaignResults(tmp_path)
    run = results.get("k" * 24)
    assert (run.experiment, run.evaluation["actions"]) == ("fig6-hopper", "mean")
    [sampled] = results.variant_runs("why-fig6-sampled", "T200-sampled")
    assert sampled.evaluation["actions"] == "sampled"
    assert results.variant_runs("why-fig6-ppo2", "T200-ppo2") == []


def test_status_counts_the_steps_a_running_campaigns_store_has_reached(tmp_path):
    from tl_core.campaign.experiments import BY_NAME
    from tl_core.runs.store import RunStore

    [item, _] = runner.states(tmp_path, [BY_NAME["fig5-photo-finish"]])  # gamma0.99, gamma1
    store = RunStore(tmp_path / "runs.sqlite")
    for spec, step in zip(item.specs[:2], (300_000, 120_000), strict=True):
        store.set_progress(store.create_run(spec, "campaign", spec.config["steps"]), step)
    store.close()
    args = ("campaign", "status", "fig5-photo-finish", "--out", str(tmp_path), "--json")
    status = tl(*args, "--store", str(tmp_path / "runs.sqlite"))
    assert status.returncode == 0, status.stderr
    report = json.loads(status.stdout)
    rows = {v["variant"]: v["stored_steps"] for v in report["variants"]}
    assert rows == {"fig5-photo-finish/gamma0.99": 420_000, "fig5-photo-finish/gamma1": 0}
    assert report["steps_left"] == 80_000_000 - 420_000
    missing = tl(*args, "--store", str(tmp_path / "nowhere.sqlite"))
    assert missing.returncode == 2 and "no run store at" in missing.stderr

"""Probe results in the run store: kept across reopening, added to old stores without touching
what they hold, written by `tl probe` and read back by `tl probe --list`."""

import json
import sqlite3

import pytest

from tl_core.cli.main import main
from tl_core.cli.probe import list_text, stored_form
from tl_core.runs.store import RunStore, probe_result_key

QUICK = ["--probes", "constant", "--steps", "2000"]


def result_json(target="tl:q-peb", steps=2000, **extra):
    """A small probe result, as `ProbeResult.to_json()` gives it."""
    return {
        "target": target,
        "bootstraps_at_truncation": True,
        "time_aware": False,
        "verdict": "bootstraps at truncations: on the constant probe its value stays at 1.000",
        "evidence": {"constant T=5": {}, "constant T=25": {}},
        "checks": {},
        "calibration": None,
        "settings": {"step_size": 0.1},
        "steps": steps,
        "seeds": [0, 1000, 2000],
        "seconds": 1.5,
        **extra,
    }


def test_results_survive_reopening_newest_first(tmp_path):
    path = tmp_path / "runs.sqlite"
    store = RunStore(path)
    older = store.add_probe_result(result_json(steps=1000, created=100.0))
    newer = store.add_probe_result(result_json(steps=2000, created=200.0))
    store.close()
    reopened = RunStore(path)
    rows = reopened.probe_results()
    assert [row["key"] for row in rows] == [newer, older]
    assert rows[0]["result"] == result_json(steps=2000, created=200.0)
    assert rows[0]["target"] == "tl:q-peb" and rows[0]["shipped"] is False
    reopened.close()


def test_the_key_names_what_was_measured_and_a_measured_result_replaces_its_own():
    base = result_json(code_version="a")
    assert probe_result_key(base) == probe_result_key({**base, "seconds": 9.0})
    for changed in (
        {"target": "tl:q-ta"},
        {"settings": {"step_size": 0.2}},
        {"steps": 3000},
        {"seeds": [0, 1000, 3000]},
        {"evidence": {"constant T=5": {}}},
        {"code_version": "b"},
    ):
        assert probe_result_key({**base, **changed}) != probe_result_key(base), changed


def test_a_shipped_result_never_replaces_a_measured_one(tmp_path):
    store = RunStore(tmp_path / "runs.sqlite")
    measured = result_json(created=300.0, seconds=2.0)
    key = store.add_probe_result(measured)
    assert store.add_probe_result({**measured, "seconds": 7.0}, shipped=True) == key
    (row,) = store.probe_results()
    assert row["result"]["seconds"] == 2.0 and row["shipped"] is False
    store.add_probe_result({**measured, "seconds": 3.0})
    assert [row["result"]["seconds"] for row in store.probe_results()] == [3.0]
    store.close()


def test_an_old_store_gains_the_table_and_keeps_everything_else(tmp_path):
    path = tmp_path / "old.sqlite"
    store = RunStore(path)
    store.close()
    with sqlite3.connect(path) as db:
        db.execute("DROP TABLE probe_results")
        db.execute(
            "INSERT INTO runs (id, key, preset, kind, agent, seed, config, version, status, "
            "created, updated) VALUES ('r1','k','two-goal','tabular','standard',0,'{}','1',"
            "'done',1.0,1.0)"
        )
        db.execute("INSERT INTO curve (run_id, step, data) VALUES ('r1', 10, '{\"x\": 1}')")
    before = dump_except_probes(path)
    store = RunStore(path)
    store.add_probe_result(result_json())
    assert len(store.probe_results()) == 1
    assert store.get("r1")["status"] == "done" and store.curve("r1") == [{"x": 1}]
    store.close()
    assert dump_except_probes(path) == before


def dump_except_probes(path) -> list[str]:
    with sqlite3.connect(path) as db:
        return [line for line in db.iterdump() if "probe_results" not in line]


def test_tl_probe_records_what_it_measures_and_list_reads_it_back(tmp_path, capsys):
    store = str(tmp_path / "runs.sqlite")
    assert main(["probe", "tl:q-peb", *QUICK, "--store", store, "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert main(["probe", "--list", "--store", store, "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    stored = row["result"]
    assert {k: v for k, v in stored.items() if k not in ("code_version", "created")} == {
        **printed,
        "overrides": {},
    }
    assert stored["bootstraps_at_truncation"] is True and row["shipped"] is False
    assert main(["probe", "--list", "--store", store]) == 0
    text = capsys.readouterr().out
    assert "tl:q-peb" in text and "default settings" in text and "2,000 x 3" in text


def test_the_list_shows_the_settings_given_and_marks_shipped_rows():
    measured = stored_form(result_json(), {"replay_buffer_kwargs": {"x": False}})
    rows = [
        {"result": measured, "shipped": False},
        {"result": stored_form(result_json(target="tl:q-ta"), {}), "shipped": True},
    ]
    lines = list_text(rows).splitlines()
    assert lines[0].split()[:2] == ["target", "settings"]
    assert "replay_buffer_kwargs.x=false" in lines[1] and "(shipped)" not in lines[1]
    assert "tl:q-ta (shipped)" in lines[3] and "default settings" in lines[3]
    assert lines[2].strip().startswith("bootstraps at truncations")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["probe", "--list", "tl:q-peb"], "takes no TARGET"),
        (["probe", "--list", "--steps", "10"], "only --store and --json"),
        (["probe", "--list", "--set", "a=1"], "only --store and --json"),
        (["probe"], "needs a TARGET"),
    ],
)
def test_bad_list_usage_exits_2_with_one_line(argv, message, capsys, tmp_path):
    assert main([*argv, "--store", str(tmp_path / "runs.sqlite")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tl: error:") and message in err and err.count("\n") == 1


def test_a_store_that_cannot_open_fails_before_training(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["probe", "tl:q-peb", *QUICK, "--store", str(blocker / "runs.sqlite")]) == 2
    err = capsys.readouterr().err
    assert "cannot open the run store" in err and "training on" not in err

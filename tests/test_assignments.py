"""The assignments' autograder (lessons/assignments/grade.py) on real training: it fails each
starter and passes each teacher's solution, decided by the probe's values against the exact
ones (`tl_core/probe/answers.py`), never by reading the code.

Each grading is the command a student runs, `python -m lessons.assignments.grade`, with the
assignment's own budget and seeds; the four run side by side, in processes of their own.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from lessons.assignments.grade import main

ROOT = Path(__file__).resolve().parents[1]
GRADINGS = {
    "peb_dqn starter": ("peb_dqn",),
    "peb_dqn solution": ("peb_dqn", "--solution"),
    "reset_obs_ppo starter": ("reset_obs_ppo",),
    "reset_obs_ppo solution": ("reset_obs_ppo", "--solution"),
}
CHECK = re.compile(r"^(PASS|FAIL)  (\S+(?: T=\d+)?)", re.MULTILINE)


@pytest.fixture(scope="module")
def graded() -> dict[str, tuple[int, str]]:
    """Each grading's exit code and report."""
    command = [sys.executable, "-m", "lessons.assignments.grade"]
    running = {
        name: subprocess.Popen(
            [*command, *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for name, args in GRADINGS.items()
    }
    results = {}
    for name, process in running.items():
        out, err = process.communicate(timeout=600)
        results[name] = (process.returncode, out + err)
    return results


def marks(report: str) -> dict[str, str]:
    return {name: mark for mark, name in CHECK.findall(report)}


def test_the_dqn_starter_fails_as_it_treats_truncations_as_terminations(graded):
    code, report = graded["peb_dqn starter"]
    assert code == 1, report
    assert marks(report) == {
        "constant T=5": "FAIL",
        "constant T=25": "FAIL",
        "calibration T=50": "PASS",
        "last-state T=5": "FAIL",
        "terminal-at-limit T=5": "PASS",
        "verdict": "FAIL",
    }, report
    assert "it matches: treats truncations as terminations" in report
    assert "FAILED" in report


def test_the_dqn_solution_passes_every_check(graded):
    code, report = graded["peb_dqn solution"]
    assert code == 0, report
    assert set(marks(report).values()) == {"PASS"} and len(marks(report)) == 6, report
    assert "6 of 6 checks pass: PASSED" in report


def test_the_ppo_starter_fails_on_the_last_state_probe_only(graded):
    code, report = graded["reset_obs_ppo starter"]
    assert code == 1, report
    assert marks(report) == {
        "constant T=5": "PASS",
        "constant T=25": "PASS",
        "last-state T=5": "FAIL",
        "terminal-at-limit T=5": "PASS",
        "verdict": "PASS",
    }, report
    assert "it matches: bootstraps from the reset observation" in report


def test_the_ppo_solution_passes_every_check(graded):
    code, report = graded["reset_obs_ppo solution"]
    assert code == 0, report
    assert set(marks(report).values()) == {"PASS"} and len(marks(report)) == 5, report


def test_a_target_that_cannot_be_imported_is_a_usage_error(capsys):
    assert main(["peb_dqn", "--target", "no_such_module_here:make_agent"]) == 2
    assert "cannot import 'no_such_module_here'" in capsys.readouterr().err

"""Lessons: validated on load, every number they state checked against the code."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.lessons import (
    LESSONS_DIR,
    PLACEHOLDER,
    load_lessons,
    normalise_number,
    parse_lesson,
    render,
    unchecked_numbers,
)
from tl_core import claims

EXPECTED_ORDER = [
    "time-limits-and-the-return",
    "the-last-moment",
    "state-aliasing-and-value-leakage",
    "queue-of-cars",
    "time-awareness-in-control",
    "the-discount-factor",
    "partial-episode-bootstrapping",
    "peb-in-control",
    "timeouts-and-experience-replay",
    "why-time-unaware-agents-often-do-fine",
    "check-your-own-code",
    "pitfalls-in-your-own-loop",
    "summary",
]


def test_the_shipped_lessons_load_in_order_without_errors():
    lessons = load_lessons()
    assert lessons.errors == []
    assert [lesson.id for lesson in lessons.lessons] == EXPECTED_ORDER
    short = [lesson.id for lesson in lessons.lessons if len(lesson.steps) < 2]
    assert short == [], f"lessons of fewer than 2 steps: {short}"


@pytest.mark.parametrize("name", sorted(claims.CLAIMS))
def test_every_claim_agrees_with_the_paper(name):
    claim = claims.CLAIMS[name]
    value = claim.compute()
    if claim.paper is not None:
        assert value == pytest.approx(claim.paper, abs=claim.tolerance)


def test_the_papers_headline_numbers_are_what_the_lessons_print():
    assert claims.value("two_goal_value_beside_50") == "49"
    assert claims.value("two_goal_value_beside_20") == "19"
    assert claims.value("last_moment_p_jump_t2") == "50%"
    assert claims.value("last_moment_p_jump_t3") == "0%"


@pytest.mark.parametrize("lesson", load_lessons().lessons, ids=lambda lesson: lesson.id)
def test_every_number_a_lesson_states_is_checked_against_the_code(lesson):
    assert unchecked_numbers(lesson) == []
    for number, name in lesson.numbers.items():
        assert float(claims.CLAIMS[name].compute()) == float(normalise_number(number)), (
            f"{lesson.path.name}: {number} is not what {name} computes"
        )
    for step in lesson.steps:
        for text in step.texts:  # the exercise's prompt and explanation too
            rendered = render(text)
            assert not PLACEHOLDER.search(rendered) and "{{" not in rendered


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD = """+++
id = "tiny"
title = "A tiny lesson"
[[steps]]
title = "One"
view = "two-goal"
settings = { compare = true, time_limit = 3 }
question = "Why?"
answer = "Because."
+++

## One

The cell beside the 50 goal is worth {{claim:two_goal_value_beside_50}}.
"""


def test_a_good_lesson_file(tmp_path):
    lesson = parse_lesson(write(tmp_path, "tiny.md", GOOD))
    assert lesson.id == "tiny" and lesson.steps[0].view == "two-goal"
    assert "worth 49." in render(lesson.steps[0].text)


@pytest.mark.parametrize(
    "change, line, message",
    [
        (('view = "two-goal"', 'view = "no-such-view"'), 4, "unknown view"),
        (("time_limit = 3", "time_limit = 0"), 4, "time_limit must be at least 1"),
        (("compare = true", "compare = 3"), 4, "compare must be a bool"),
        (("compare = true", "speed = 3"), 4, "unknown setting"),
        (('title = "One"\n', 'title = "Two"\n'), 4, "has no '## Two' section"),
        (("{{claim:two_goal_value_beside_50}}", "{{claim:nonsense}}"), 14, "unknown claim"),
        (('question = "Why?"\n', ""), 4, "an answer needs a question"),
        (('id = "tiny"', 'id = "Tiny Lesson"'), 2, "bad id"),
        (
            ("settings = { compare = true, time_limit = 3 }", "settings = { compare = "),
            7,
            "bad front matter",
        ),
    ],
)
def test_a_malformed_lesson_is_reported_with_its_file_and_line(tmp_path, change, line, message):
    text = GOOD.replace(*change)
    assert text != GOOD
    write(tmp_path, "bad.md", text)
    write(tmp_path, "good.md", GOOD.replace('id = "tiny"', 'id = "good"'))
    loaded = load_lessons(tmp_path)
    assert [lesson.id for lesson in loaded.lessons] == ["good"]  # the others keep working
    [error] = loaded.errors
    assert error.path.name == "bad.md" and message in error.message
    assert error.line == line, str(error)
    assert str(error).startswith(f"{tmp_path / 'bad.md'}:{line}: ")


def test_duplicate_ids_and_missing_front_matter(tmp_path):
    write(tmp_path, "a.md", GOOD)
    write(tmp_path, "b.md", GOOD)
    write(tmp_path, "c.md", "## no front matter\n")
    loaded = load_lessons(tmp_path)
    assert [lesson.path.name for lesson in loaded.lessons] == ["a.md"]
    messages = sorted(error.message for error in loaded.errors)
    assert any("is taken by a.md" in m for m in messages)
    assert any("starts with a '+++' line" in m for m in messages)


def tl(*args):
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_tl_lessons_lists_them():
    out = tl("lessons", "--json")
    assert out.returncode == 0, out.stderr
    listed = json.loads(out.stdout)
    assert [lesson["id"] for lesson in listed] == EXPECTED_ORDER
    assert all(
        {"id", "title", "steps"} <= set(lesson) and isinstance(lesson["steps"], list)
        for lesson in listed
    )
    text = tl("lessons").stdout
    assert "The Last Moment problem" in text


def test_tl_lessons_reports_a_bad_file_and_lists_the_others(tmp_path):
    write(tmp_path, "good.md", GOOD)
    write(
        tmp_path,
        "bad.md",
        GOOD.replace('id = "tiny"', 'id = "bad"').replace('view = "two-goal"', 'view = "nowhere"'),
    )
    out = tl("lessons", "--dir", str(tmp_path), "--json")
    assert out.returncode == 1
    assert [lesson["id"] for lesson in json.loads(out.stdout)] == ["tiny"]
    assert "bad.md:4: " in out.stderr and "unknown view" in out.stderr


def test_the_lessons_directory_is_the_repositorys():
    assert Path(__file__).resolve().parents[1] / "lessons" == LESSONS_DIR

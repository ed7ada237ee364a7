"""Exercises: parsed and validated on load, each answer computed by its claim and checked
against a closed form worked out by hand."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.lesson_player import class_answers_text
from app.lessons import Exercise, load_lessons, parse_lesson, parse_number
from tl_core import claims

LESSONS = load_lessons().lessons
EXERCISES = [
    (lesson, step) for lesson in LESSONS for step in lesson.steps if step.exercise is not None
]


def test_at_least_twelve_exercises_and_one_in_every_lesson():
    assert len(EXERCISES) >= 12
    assert {lesson.id for lesson, _ in EXERCISES} == {lesson.id for lesson in LESSONS}
    kinds = {step.exercise.kind for _, step in EXERCISES}
    assert kinds == {"number", "choice"}


@pytest.mark.parametrize(
    "lesson, step", EXERCISES, ids=[f"{lesson.id}:{step.title}" for lesson, step in EXERCISES]
)
def test_every_exercise_is_answered_by_its_claim(lesson, step):
    exercise = step.exercise
    computed = claims.CLAIMS[exercise.claim].compute()
    assert exercise.answer == computed
    if exercise.kind == "choice":
        [right] = [
            c
            for c, v in zip(exercise.choices, exercise.values, strict=True)
            if v == pytest.approx(computed, abs=exercise.tolerance)
        ]
        assert exercise.right_choice == right
        assert exercise.check(right).right
        assert not any(exercise.check(c).right for c in exercise.choices if c != right)
    else:
        assert exercise.check(f"{computed!r}").right
        assert not exercise.check(f"{computed + 2 * exercise.tolerance + 0.01!r}").right
        assert exercise.tolerance <= max(0.5, 0.02 * abs(computed))  # a real prediction


# the same answers, worked out by hand from the paper's set-ups
CLOSED_FORMS = {
    "last_moment_return_quarter_t2": 0.25 - 0.25**2,  # J(p) = p - p^2
    "last_moment_return_half_t3": -2 * 0.5**2 + 0.5**3,  # J(p) = -2p^2 + p^3
    "last_moment_time_aware_jump_step_t3": 3,
    "two_goal_papers_recursion_two_from_50": -1 + 0.99 * 2 / 3 * 49,
    "two_goal_time_aware_two_from_50_two_steps_left": -1 + 0.99 * 49,
    "two_goal_centre_time_unlimited_value": -1 - 0.99 - 0.99**2 + 0.99**3 * 49,
    "two_goal_cells_in_reach_two_steps_left": 10,
    "two_goal_cells_heading_for_the_far_goal": 4,
    "two_goal_peb_target_at_a_timeout": -1 + 0.99 * (-1 - 0.99 + 0.99**2 * 49),
    "two_goal_standard_target_at_a_timeout": -1,
    "queue_slot0_chance_with_nine_left": 0.8**9,
    "remaining_time_feature_five_of_fifteen_left": 1 - 2 * 10 / 15,
    "pendulum_time_limited_value_ten_left": (1 - 0.99**10) / (1 - 0.99),
    "photo_finish_last_reward_weight": 0.99**299,
    "peb_hopper_perceived_continuation": 1 - 1 / 200,
    "cube_pusher_standard_value_of_a_constant_reward": 1 / (1 - 0.99 * (1 - 1 / 50)),
    "replay_peb_target_ten_from_goal": -11,
    "discussion_time_unaware_value_short_limit": 1 / (1 - 0.99 * (1 - 1 / 100)),
    "pitfall_bootstrap_value_a": 1 + 0.9 * 0.1 / (1 - 0.9),
    "ta_target_at_a_truncation": 1,
    "gymnasium_flags_at_a_termination_on_the_limit": 1 + 2,  # terminated and truncated
    "probe_treatment_that_ignores_the_limit": 0,  # bootstrapping
}


@pytest.mark.parametrize("name", sorted(CLOSED_FORMS))
def test_an_exercise_claim_equals_its_closed_form(name):
    assert claims.CLAIMS[name].compute() == pytest.approx(CLOSED_FORMS[name], abs=1e-9)


def test_typed_answers_are_read_as_numbers():
    assert parse_number(" 2/3 ") == pytest.approx(2 / 3)
    assert parse_number("−0.375") == -0.375 and parse_number("50%") == 0.5
    for bad in ("", "abc", "1/0", "nan", "inf", "1,5"):
        with pytest.raises(ValueError):
            parse_number(bad)


LESSON = """+++
id = "tiny"
title = "A tiny lesson"
[[steps]]
title = "One"
view = "last-moment"

[steps.exercise]
prompt = "Best P(jump) at T=2?"
kind = "number"
claim = "last_moment_p_jump_t2"
explain = "Half the time."

[[steps]]
title = "Two"
view = "last-moment"

[steps.exercise]
prompt = "Which step?"
kind = "choice"
choices = ["first", "last"]
values = [1, 3]
claim = "last_moment_time_aware_jump_step_t3"
+++

## One

Text.

## Two

More.
"""


def test_a_lesson_with_exercises(tmp_path):
    path = tmp_path / "tiny.md"
    path.write_text(LESSON)
    lesson = parse_lesson(path)
    number, choice = (step.exercise for step in lesson.steps)
    assert number.answer == 0.5 and number.tolerance == 0.01 and number.explain == "Half the time."
    assert number.check("0.5").right and number.check("1/2").right
    assert not number.check("0.52").right
    assert choice.right_choice == "last" and choice.answer_text() == "last"
    assert not choice.check("first").right
    with pytest.raises(ValueError, match="choose one"):
        choice.check("")


@pytest.mark.parametrize(
    "change, line, message",
    [
        (('kind = "number"', 'kind = "slider"'), 8, "kind must be one of number, choice"),
        (("last_moment_p_jump_t2", "no_such_claim"), 8, "unknown claim 'no_such_claim'"),
        (('prompt = "Best P(jump) at T=2?"\n', ""), 8, "needs a 'prompt'"),
        (('explain = "Half the time."', "answer = 0.5"), 8, "unknown key 'answer'"),
        (('kind = "number"', 'kind = "number"\ntolerance = -1'), 8, "tolerance must be"),
        (('kind = "number"', 'kind = "number"\nchoices = ["a", "b"]'), 8, "takes no choices"),
        (("values = [1, 3]", "values = [3, 3]"), 18, "exactly one choice worth"),
        (("values = [1, 3]", "values = [1, 2]"), 18, "not 0"),
        (("values = [1, 3]\n", ""), 18, "are not numbers"),
        (("values = [1, 3]", "values = [1]"), 18, "one number in values for each"),
        (('choices = ["first", "last"]', 'choices = ["first"]'), 18, "at least two labels"),
        (("Half the time.", "{{claim:nonsense}}"), 12, "unknown claim 'nonsense'"),
    ],
)
def test_a_malformed_exercise_is_reported_with_its_file_and_line(tmp_path, change, line, message):
    text = LESSON.replace(*change)
    assert text != LESSON
    (tmp_path / "bad.md").write_text(text)
    loaded = load_lessons(tmp_path)
    [error] = loaded.errors
    assert message in error.message, error.message
    assert error.line == line, str(error)


def test_the_teachers_table_counts_answers_without_names():
    text = class_answers_text({"0.5": (3, True), "0.25": (1, False)})
    assert "(4 answered, 3 right)" in text
    assert "| 0.5 (right) | 3 |" in text and "| 0.25 | 1 |" in text
    assert text.index("0.5 (right)") < text.index("| 0.25 |")  # the most given first
    assert "none yet" in class_answers_text({})


def test_tl_lessons_json_shows_each_exercise_with_its_answer_and_claim():
    out = subprocess.run(
        [sys.executable, "-m", "app.cli", "lessons", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert out.returncode == 0, out.stderr
    listed = [step["exercise"] for lesson in json.loads(out.stdout) for step in lesson["steps"]]
    shown = [exercise for exercise in listed if exercise is not None]
    assert len(shown) == len(EXERCISES)
    for exercise, (_, step) in zip(shown, EXERCISES, strict=True):
        expected: Exercise = step.exercise
        assert exercise["prompt"] == expected.prompt and exercise["kind"] == expected.kind
        assert exercise["claim"] == expected.claim
        assert exercise["answer"] == pytest.approx(claims.CLAIMS[expected.claim].compute())
        assert exercise["tolerance"] == pytest.approx(expected.tolerance)
        assert exercise["choices"] == list(expected.choices)
        assert exercise["right_choice"] == expected.right_choice
        assert exercise["explain"] == expected.explain

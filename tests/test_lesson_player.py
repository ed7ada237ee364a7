"""The lesson player in a real browser: every step of every lesson sets up its view."""

import pytest
from playwright.sync_api import expect

from app.lessons import load_lessons, render
from app.views import view_title
from tests.dashboard_support import choose_option, open_dashboard, save_page
from tests.lesson_support import (
    check_choice,
    check_number,
    exercise_step,
    go_to_step,
    open_page,
)

LESSONS = load_lessons().lessons


def first_line(markdown: str) -> str:
    """A piece of the rendered text that shows as plain text in the page."""
    text = render(markdown).split("\n")[0]
    for mark in ("**", "*", "`"):
        text = text.replace(mark, "")
    return text[:40]


def test_stepping_through_every_lesson(server, browser):
    page = open_dashboard(browser, server.url, scene=False)
    for number, lesson in enumerate(LESSONS, start=1):
        choose_option(page, "Lesson", f"{number}. {lesson.title}")
        for index, step in enumerate(lesson.steps):
            heading = f"Step {index + 1} of {len(lesson.steps)}: {step.title}"
            page.get_by_text(heading).wait_for(timeout=20_000)
            view = page.get_by_role("combobox", name="View")
            expect(view).to_have_value(view_title(step.view), timeout=20_000)
            if index == 0:
                save_page(page, f"lesson-{lesson.id}")  # the panel: the scene is moved out
            if step.answer:
                answer = page.get_by_text("Answer:")
                assert answer.count() == 0 or not answer.first.is_visible()
                page.get_by_role("button", name="Show the answer").click()
                page.get_by_text("Answer:").first.wait_for(timeout=5_000)
            if index + 1 < len(lesson.steps):
                page.get_by_role("button", name="Next").click()
        # and back
        if len(lesson.steps) > 1:
            page.get_by_role("button", name="Prev").click()
            page.get_by_text(f"Step {len(lesson.steps) - 1} of {len(lesson.steps)}").wait_for(
                timeout=10_000
            )
    assert page.get_by_text("cannot be applied").count() == 0
    page.close()


@pytest.mark.parametrize("lesson", LESSONS[:1], ids=lambda lesson: lesson.id)
def test_a_step_applies_its_settings_to_the_view(server, browser, lesson):
    page = open_dashboard(browser, server.url, scene=False)
    choose_option(page, "Lesson", f"1. {lesson.title}")
    page.get_by_role("button", name="Next").click()  # step 2: TA, Compare off
    page.get_by_text("Step 2 of").wait_for(timeout=10_000)
    page.wait_for_timeout(800)
    assert page.get_by_label("Time-aware (TA)").is_checked()
    assert not page.get_by_label("Compare").is_checked()
    assert first_line(lesson.steps[1].text) in page.content()
    page.close()


def test_an_exercise_is_checked_wrong_then_right_through_the_page(server, browser):
    number, lesson, index = exercise_step("time-limits-and-the-return", "number")
    exercise = lesson.steps[index].exercise
    page = open_page(browser, server.url, scene=False)
    go_to_step(page, number, lesson, index)
    page.get_by_text("Predict, then check").wait_for(timeout=10_000)
    assert page.get_by_text("the answer is").count() == 0  # predict first

    check_number(page, "not a number")
    page.get_by_text("is not a number").wait_for(timeout=5_000)

    check_number(page, f"{exercise.answer + 10 * exercise.tolerance + 1:g}")
    verdict = page.locator("p", has_text="Not quite")
    verdict.wait_for(timeout=5_000)
    assert f"the answer is {exercise.answer_text()}" in verdict.inner_text()

    check_number(page, f"{exercise.answer:g}")
    page.get_by_text(f"Right: {exercise.answer_text()}").wait_for(timeout=5_000)
    assert page.get_by_text("Not quite").count() == 0
    page.close()


def test_a_choice_exercise_is_checked_through_the_page(server, browser):
    number, lesson, index = exercise_step("state-aliasing-and-value-leakage", "choice")
    exercise = lesson.steps[index].exercise
    wrong = next(choice for choice in exercise.choices if choice != exercise.right_choice)
    page = open_page(browser, server.url, scene=False)
    go_to_step(page, number, lesson, index)
    check_choice(page, wrong)
    page.get_by_text(f"Not quite: you answered {wrong}").wait_for(timeout=5_000)
    check_choice(page, exercise.right_choice)
    page.get_by_text(f"Right: {exercise.right_choice}").wait_for(timeout=5_000)
    page.close()

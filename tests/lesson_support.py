"""Finding and answering the lessons' exercises in a real page."""

from __future__ import annotations

from app.lessons import Lesson, load_lessons
from tests.dashboard_support import choose_option, new_page

LESSONS = load_lessons().lessons


def exercise_step(lesson_id: str, kind: str) -> tuple[int, Lesson, int]:
    """The first step of a lesson whose exercise is of `kind`: (menu number, lesson, index)."""
    for number, lesson in enumerate(LESSONS, start=1):
        if lesson.id != lesson_id:
            continue
        for index, step in enumerate(lesson.steps):
            if step.exercise is not None and step.exercise.kind == kind:
                return number, lesson, index
    raise LookupError(f"{lesson_id} has no {kind} exercise")


def go_to_step(page, number: int, lesson: Lesson, index: int) -> None:
    choose_option(page, "Lesson", f"{number}. {lesson.title}")
    page.get_by_text(f"Step 1 of {len(lesson.steps)}").wait_for(timeout=15_000)
    for step in range(1, index + 1):
        page.get_by_role("button", name="Next").click()
        page.get_by_text(f"Step {step + 1} of {len(lesson.steps)}").wait_for(timeout=15_000)


def answer_box(page):
    """The exercise's number input (viser's text inputs are not tied to their labels)."""
    return page.locator(
        "xpath=//label[normalize-space()='Your answer']"
        "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input"
    )


def check_number(page, answer: str) -> None:
    answer_box(page).fill(answer)
    page.wait_for_timeout(200)  # the page sends typed text at most every 50 ms
    page.get_by_role("button", name="Check", exact=True).click()


def check_choice(page, choice: str) -> None:
    choose_option(page, "Your choice", choice)
    page.get_by_role("button", name="Check", exact=True).click()


def open_page(browser, url: str, width: int = 1400, height: int = 850, scene: bool = True):
    """A dashboard page, waited for as long as a busy machine needs to build it; `scene=False`
    moves the 3D view out (`dashboard_support.new_page`)."""
    page = new_page(browser, width, height, scene)
    page.goto(url)
    page.get_by_role("combobox", name="View").wait_for(timeout=120_000)
    return page

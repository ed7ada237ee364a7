"""Classroom mode: the teacher's link, students following and detaching, who may start what."""

import re
import urllib.parse

import pytest

from app.classroom import Classroom
from app.views import view_title
from tests.dashboard_support import (
    ServeProcess,
    choose_option,
    choose_view,
    open_dashboard,
    save_page,
)
from tests.lesson_support import check_number, exercise_step, open_page


@pytest.fixture(scope="module")
def classroom_server(tmp_path_factory):
    serve = ServeProcess(
        tmp_path_factory.mktemp("classroom") / "runs.sqlite", extra=("--classroom",)
    )
    yield serve
    serve.stop()


def test_the_teacher_token_is_random_and_compared_whole():
    a, b = Classroom(), Classroom()
    assert a.token != b.token and len(a.token) >= 32
    assert a.is_teacher_path(f"/teacher/{a.token}")
    assert not a.is_teacher_path(f"/teacher/{b.token}")
    assert not a.is_teacher_path(f"/teacher/{a.token[:-1]}")
    assert not a.is_teacher_path("/") and not a.is_teacher_path(None)
    link = a.teacher_link("example.org", 8080)
    query = urllib.parse.parse_qs(urllib.parse.urlparse(link).query)
    assert query["websocket"] == [f"ws://example.org:8080/teacher/{a.token}"]


def test_students_follow_the_teacher_and_can_explore_on_their_own(classroom_server, browser):
    assert classroom_server.teacher_link and classroom_server.url not in ("",)
    token = classroom_server.teacher_link.rsplit("%2F", 1)[-1]
    assert token not in "".join(classroom_server.output[:-1])  # printed once, in the link
    teacher = open_dashboard(browser, classroom_server.teacher_link, scene=False)
    student = open_dashboard(browser, classroom_server.url, scene=False)
    teacher.get_by_text("You are the teacher").wait_for(timeout=10_000)
    student.get_by_text("you follow the teacher").wait_for(timeout=10_000)

    choose_option(teacher, "Lesson", "2. The Last Moment problem")
    student.get_by_text("Step 1 of 4: A trap with a reward").wait_for(timeout=15_000)
    teacher.get_by_role("button", name="Next").click()
    student.get_by_text("Step 2 of 4: Longer episodes").wait_for(timeout=15_000)

    student.get_by_label("Explore on my own").click()
    student.wait_for_timeout(500)
    teacher.get_by_role("button", name="Next").click()
    teacher.get_by_text("Step 3 of 4").wait_for(timeout=10_000)
    student.wait_for_timeout(2000)
    assert student.get_by_text("Step 2 of 4: Longer episodes").is_visible()

    student.get_by_label("Explore on my own").click()  # re-attach
    student.get_by_text("Step 3 of 4: Knowing the time").wait_for(timeout=15_000)
    teacher.close()
    student.close()


def test_a_wrong_token_is_a_student_and_students_cannot_start_ppo(classroom_server, browser):
    good = classroom_server.teacher_link
    bad = good[:-3] + ("aaa" if not good.endswith("aaa") else "bbb")
    page = open_dashboard(browser, bad, scene=False)
    page.get_by_text("you follow the teacher").wait_for(timeout=10_000)
    page.get_by_label("Explore on my own").click()
    choose_view(page, view_title("learning-curves"))
    choose_option(page, "Experiment", "Fig. 3: Ant TA vs PPO")  # nothing shipped: it needs training
    page.get_by_text("nothing is stored or shipped for Ant-v5").first.wait_for(timeout=20_000)
    page.get_by_role("button", name=re.compile("^Train")).click()
    page.get_by_text("only the teacher starts PPO runs").first.wait_for(timeout=20_000)
    page.close()


class Member:
    """A classroom member as `Classroom.may_start` sees it."""

    def __init__(self, is_teacher: bool) -> None:
        self.is_teacher, self.is_student, self.runs_started = is_teacher, not is_teacher, 0

    def set_paused(self, paused: bool) -> None:
        pass


def test_while_paused_students_start_nothing_and_the_teacher_still_may():
    room, student, teacher = Classroom(student_quota=5), Member(False), Member(True)
    room.join(student)
    assert room.may_start(student, "tabular", 2) == (True, "")
    room.set_paused(True)
    allowed, reason = room.may_start(student, "tabular", 2)
    assert not allowed and "paused" in reason
    assert room.may_start(teacher, "ppo", 2) == (True, "")
    room.set_paused(False)
    assert room.may_start(student, "tabular", 2) == (True, "")
    assert not room.may_start(student, "tabular", 6)[0]  # over the quota


@pytest.fixture(scope="module")
def room(classroom_server, browser):
    """A teacher and two students at the first lesson's number exercise (small pages: three
    software-rendered ones share the machine)."""
    teacher = open_page(browser, classroom_server.teacher_link, 1100, 700, scene=False)
    students = [open_page(browser, classroom_server.url, 900, 600, scene=False) for _ in range(2)]
    number, lesson, index = exercise_step("time-limits-and-the-return", "number")
    choose_option(teacher, "Lesson", f"{number}. {lesson.title}")
    for _ in range(index):
        teacher.get_by_role("button", name="Next").click()
    step = f"Step {index + 1} of {len(lesson.steps)}: {lesson.steps[index].title}"
    for page in (teacher, *students):
        page.get_by_text(step).wait_for(timeout=20_000)
    yield teacher, students, lesson.steps[index].exercise
    for page in (teacher, *students):
        page.close()


def test_the_teacher_sees_the_class_answers_live(room):
    teacher, (first, second), exercise = room
    teacher.get_by_text("The class's answers: none yet").wait_for(timeout=10_000)
    right, wrong = f"{exercise.answer:g}", f"{exercise.answer + 1:g}"
    check_number(first, right)
    teacher.get_by_text("(1 answered, 1 right)").wait_for(timeout=10_000)
    check_number(second, wrong)
    teacher.get_by_text("(2 answered, 1 right)").wait_for(timeout=10_000)
    assert teacher.get_by_role("cell", name=f"{exercise.answer_text()} (right)").is_visible()
    assert teacher.get_by_role("cell", name=wrong, exact=True).is_visible()
    check_number(second, right)  # a student's latest answer replaces the earlier one
    teacher.get_by_text("(2 answered, 2 right)").wait_for(timeout=10_000)
    assert teacher.get_by_role("cell", name=wrong, exact=True).count() == 0
    assert first.get_by_text("The class's answers").count() == 0  # the teacher's alone


def test_pausing_reaches_every_student_and_resuming_gives_the_page_back(room):
    teacher, students, exercise = room
    teacher.get_by_role("button", name="Pause the students").click()
    for student in students:
        student.get_by_text("Paused by the teacher").wait_for(timeout=10_000)
    teacher.get_by_role("button", name="Resume the students").wait_for(timeout=5_000)
    assert teacher.get_by_text("Paused by the teacher").count() == 0

    student = students[0]
    wrong = f"{exercise.answer + 5:g}"
    student.get_by_text("Predict, then check").wait_for(timeout=5_000)
    # the modal covers the page; a click that reaches the button anyway changes nothing
    student.get_by_role("button", name="Check", exact=True).dispatch_event("click")
    student.wait_for_timeout(1_500)
    assert student.get_by_text(f"you answered {wrong}").count() == 0

    teacher.get_by_role("button", name="Resume the students").click()
    for page in students:
        page.get_by_text("Paused by the teacher").wait_for(state="detached", timeout=10_000)
    check_number(student, wrong)
    student.get_by_text(f"you answered {wrong}").wait_for(timeout=10_000)


def test_large_text_enlarges_the_teachers_lesson(room):
    teacher, (student, _), _ = room
    paragraph = teacher.locator("p", has_text="Here the task really ends").first

    def size() -> float:
        return float(paragraph.evaluate("e => parseFloat(getComputedStyle(e).fontSize)"))

    before = size()
    assert teacher.locator("h3", has_text="Step 2 of").count() == 0
    teacher.get_by_label("Large text").click()
    teacher.locator("h3", has_text="Step 2 of").wait_for(timeout=10_000)
    assert size() >= 1.3 * before
    save_page(teacher, "classroom-teacher-large-text")
    assert float(
        student.locator("p", has_text="Here the task really ends").first.evaluate(
            "e => parseFloat(getComputedStyle(e).fontSize)"
        )
    ) == pytest.approx(before)  # the teacher's page only
    teacher.get_by_label("Large text").click()
    teacher.locator("h3", has_text="Step 2 of").wait_for(state="detached", timeout=10_000)
    assert size() == pytest.approx(before)

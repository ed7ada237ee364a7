"""Classroom mode: the teacher's link, students following and detaching, who may start what."""

import re
import urllib.parse

import pytest

from app.classroom import Classroom
from tests.dashboard_support import ServeProcess, choose_option, choose_view, open_dashboard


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
    teacher = open_dashboard(browser, classroom_server.teacher_link)
    student = open_dashboard(browser, classroom_server.url)
    teacher.get_by_text("You are the teacher").wait_for(timeout=10_000)
    student.get_by_text("you follow the teacher").wait_for(timeout=10_000)

    choose_option(teacher, "Lesson", "2. The Last Moment problem")
    student.get_by_text("Step 1 of 3: A trap with a reward").wait_for(timeout=15_000)
    teacher.get_by_role("button", name="Next").click()
    student.get_by_text("Step 2 of 3: Longer episodes").wait_for(timeout=15_000)

    student.get_by_label("Explore on my own").click()
    student.wait_for_timeout(500)
    teacher.get_by_role("button", name="Next").click()
    teacher.get_by_text("Step 3 of 3").wait_for(timeout=10_000)
    student.wait_for_timeout(2000)
    assert student.get_by_text("Step 2 of 3: Longer episodes").is_visible()

    student.get_by_label("Explore on my own").click()  # re-attach
    student.get_by_text("Step 3 of 3: Knowing the time").wait_for(timeout=15_000)
    teacher.close()
    student.close()


def test_a_wrong_token_is_a_student_and_students_cannot_start_ppo(classroom_server, browser):
    good = classroom_server.teacher_link
    bad = good[:-3] + ("aaa" if not good.endswith("aaa") else "bbb")
    page = open_dashboard(browser, bad)
    page.get_by_text("you follow the teacher").wait_for(timeout=10_000)
    page.get_by_label("Explore on my own").click()
    choose_view(page, "Walker2d (Fig. 6)")  # nothing shipped for it: it would need training
    page.get_by_text("nothing stored for these settings").first.wait_for(timeout=20_000)
    page.get_by_role("button", name=re.compile("^Train")).click()
    page.get_by_text("only the teacher starts PPO runs").first.wait_for(timeout=20_000)
    page.close()

"""The lesson player: a lesson's steps in the side panel, each setting up the view it needs.

Each step shows its text (numbers filled in by the code), a "try this" prompt, and a question
whose answer is revealed on demand; Prev / Next move through the steps, a progress bar tells
how far the lesson has gone, and the lesson menu jumps to any lesson. Stepping opens the
step's view with the step's settings.

In a classroom the teacher's player leads: every student's player follows the teacher's lesson
and step, unless the student ticks "Explore on my own" (unticking it re-attaches).
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from app.lessons import Lesson, load_lessons, render

if TYPE_CHECKING:
    from app.host import LessonHost

NO_LESSON = "No lesson: explore the views freely"


class LessonPlayer:
    def __init__(self, session: LessonHost, lessons: list[Lesson]) -> None:
        self.session = session
        self.lessons = lessons
        self.lesson: Lesson | None = None
        self.step = 0
        self._lock = threading.RLock()
        self._setting_menu = False
        gui = session.client.gui
        in_classroom = session.is_teacher or session.is_student
        self.titles = {f"{i + 1}. {lesson.title}": lesson for i, lesson in enumerate(lessons)}
        self.folder = gui.add_folder("Lessons")
        with self.folder:
            self.menu = gui.add_dropdown(
                "Lesson", [NO_LESSON, *self.titles], initial_value=NO_LESSON
            )
            self.explore = gui.add_checkbox(
                "Explore on my own",
                False,
                visible=session.is_student,
                hint="Untick to follow the teacher again",
            )
            self.role = gui.add_markdown("", visible=in_classroom)
            self.heading = gui.add_markdown("")
            self.progress = gui.add_progress_bar(0.0, visible=False)
            self.text = gui.add_markdown("")
            self.try_this = gui.add_markdown("")
            self.question = gui.add_markdown("")
            self.reveal = gui.add_button("Show the answer", visible=False)
            self.answer = gui.add_markdown("", visible=False)
            self.moves = gui.add_button_group("Steps", ("Prev", "Next"), visible=False)
        self.menu.on_update(lambda _event: self._menu_changed())
        self.reveal.on_click(lambda _event: self._reveal())
        self.moves.on_click(lambda event: self._move(event.target.value))
        self.explore.on_update(lambda _event: self._explore_changed())
        self._update_controls()
        if in_classroom:
            self.role.content = (
                "*You are the teacher: the students follow your lesson and step.*"
                if session.is_teacher
                else "*Classroom: you follow the teacher's lesson and step.*"
            )

    @classmethod
    def with_shipped_lessons(cls, session: LessonHost) -> LessonPlayer:
        loaded = load_lessons()
        player = cls(session, loaded.lessons)
        for error in loaded.errors:
            session.client.add_notification(
                "A lesson could not be loaded", str(error), color="red", auto_close_seconds=15.0
            )
        return player

    # -- moving ---------------------------------------------------------------------------------

    @property
    def following(self) -> bool:
        """A student in a classroom who has not chosen to explore on their own."""
        return self.session.is_student and not self.explore.value

    def _menu_changed(self) -> None:
        if self._setting_menu:
            return  # our own assignment, not the user's choice
        if self.following:
            self._show_position()  # a following student stays with the teacher
            return
        lesson = self.titles.get(self.menu.value)
        self.go(lesson.id if lesson else None, 0)

    def go(self, lesson_id: str | None, step: int, driven: bool = False) -> None:
        """Show a lesson's step (or no lesson); `driven` when the teacher moved us."""
        if self.following and not driven:
            return
        with self._lock:
            lesson = next((item for item in self.lessons if item.id == lesson_id), None)
            self.lesson = lesson
            self.step = 0 if lesson is None else max(0, min(step, len(lesson.steps) - 1))
            self._show_position()
            if lesson is not None:
                self._apply_step()
        if self.session.is_teacher:
            self.session.lead_students(lesson_id, self.step)

    def _move(self, which: str) -> None:
        if self.lesson is not None:
            self.go(self.lesson.id, self.step + (1 if which == "Next" else -1))

    def _explore_changed(self) -> None:
        self._update_controls()
        if self.following:  # re-attached: catch up with the teacher
            lesson_id, step = self.session.teacher_position()
            self.go(lesson_id, step, driven=True)

    def _reveal(self) -> None:
        self.answer.visible = True
        self.reveal.visible = False

    def _update_controls(self) -> None:
        self.menu.disabled = self.following
        self.moves.visible = self.lesson is not None and not self.following

    # -- drawing --------------------------------------------------------------------------------

    def _show_position(self) -> None:
        # the page changes step at once: no heading of the new step beside the old answer
        with self.session.client.atomic():
            self._draw_position()

    def _draw_position(self) -> None:
        lesson = self.lesson
        has_lesson = lesson is not None
        title = next((t for t, item in self.titles.items() if item is lesson), NO_LESSON)
        if self.menu.value != title:
            self._setting_menu = True
            try:
                self.menu.value = title
            finally:
                self._setting_menu = False
        self.progress.visible = has_lesson
        self._update_controls()
        if not has_lesson:
            for handle in (self.heading, self.text, self.try_this, self.question, self.answer):
                handle.content = ""
            self.reveal.visible = self.answer.visible = False
            return
        step = lesson.steps[self.step]
        count = len(lesson.steps)
        self.answer.visible = False  # the last step's, revealed or not, goes first
        self.heading.content = f"**Step {self.step + 1} of {count}: {step.title}**"
        self.progress.value = round(100.0 * (self.step + 1) / count, 1)
        self.text.content = render(step.text)
        self.try_this.content = f"**Try this:** {render(step.try_this)}" if step.try_this else ""
        self.question.content = f"**Question:** {render(step.question)}" if step.question else ""
        self.answer.content = f"**Answer:** {render(step.answer)}" if step.answer else ""
        self.reveal.visible = bool(step.answer)

    def _apply_step(self) -> None:
        step = self.lesson.steps[self.step]
        view = self.session.show(step.view)
        view.apply_settings(step.settings, step.options)

"""The lesson player: a lesson's steps in the side panel, each setting up the view it needs.

Each step shows its text (numbers filled in by the code), a "try this" prompt, a question
whose answer is revealed on demand, and an exercise: a prediction typed or chosen, then
checked against the code's answer (right or wrong, the answer, why). Prev / Next move through
the steps, a progress bar tells how far the lesson has gone, and the lesson menu jumps to any
lesson. Stepping opens the step's view with the step's settings. "Large text" enlarges the
lesson for a projector.

In a classroom the teacher's player leads: every student's player follows the teacher's lesson
and step, unless the student ticks "Explore on my own" (unticking it re-attaches). The teacher
sees how many students gave each answer to the current exercise, and can pause the students'
pages.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from app.lessons import Exercise, Lesson, Verdict, load_lessons, render

if TYPE_CHECKING:
    import viser

    from app.host import LessonHost

NO_LESSON = "No lesson: explore the views freely"
CHOOSE = "(choose an answer)"
PAUSE, RESUME = "Pause the students", "Resume the students"
PAUSED_TITLE = "Paused by the teacher"
# Mantine's static class names: markdown's paragraphs (size "sm"), lists, headings, code and
# tables; not the controls' labels, whose column has a fixed width
LARGE_TEXT_CSS = """<style>
.mantine-Text-root[data-size="sm"], .mantine-List-root, .mantine-List-item {
  font-size: 1.3rem !important; line-height: 1.45 !important; }
.mantine-Title-root { font-size: 1.75rem !important; line-height: 1.25 !important; }
.mantine-Code-root { font-size: 1.1rem !important; }
.mantine-Table-th, .mantine-Table-td { font-size: 1.3rem !important; }
</style>"""


class ExercisePanel:
    """A step's exercise on the page: prompt, an input, Check, then the verdict."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.exercise: Exercise | None = None
        self.prompt = gui.add_markdown("", visible=False)
        self.number = gui.add_text(
            "Your answer", "", visible=False, hint="A number, such as 0.25, -1 or 2/3"
        )
        self.choice = gui.add_dropdown("Your choice", (CHOOSE,), visible=False)
        self.check = gui.add_button("Check", visible=False, hint="Compare with the code's answer")
        self.verdict = gui.add_markdown("", visible=False)

    def show(self, exercise: Exercise | None) -> None:
        self.exercise = exercise
        has = exercise is not None
        self.prompt.content = f"**Predict, then check:** {render(exercise.prompt)}" if has else ""
        self.number.value = ""
        if has and exercise.kind == "choice":
            self.choice.options = (CHOOSE, *exercise.choices)
        self.choice.value = CHOOSE
        self.verdict.content, self.verdict.visible = "", False
        self.prompt.visible = self.check.visible = has
        self.number.visible = has and exercise.kind == "number"
        self.choice.visible = has and exercise.kind == "choice"

    def given(self) -> str:
        if self.exercise is not None and self.exercise.kind == "choice":
            return "" if self.choice.value == CHOOSE else self.choice.value
        return self.number.value

    def judge(self) -> Verdict | None:
        """Check the answer on the page and show the verdict; None when there is nothing to
        judge yet (the page says why)."""
        exercise = self.exercise
        if exercise is None:
            return None
        try:
            verdict = exercise.check(self.given())
        except ValueError as error:
            self.verdict.content = f"*{error}*"
            self.verdict.visible = True
            return None
        answer = exercise.answer_text()
        opening = (
            f"**Right:** {answer}."
            if verdict.right
            else f"**Not quite:** you answered {verdict.given}; the answer is {answer}."
        )
        explain = render(exercise.explain)
        self.verdict.content = opening + (f"\n\n{explain}" if explain else "")
        self.verdict.visible = True
        return verdict


def class_answers_text(tally: dict[str, tuple[int, bool]]) -> str:
    """The teacher's table of the class's answers: how many students gave each, no names."""
    if not tally:
        return "**The class's answers:** none yet."
    answered = sum(count for count, _ in tally.values())
    rows = sorted(tally.items(), key=lambda item: (-item[1][0], item[0]))
    lines = [
        f"**The class's answers** ({answered} answered, "
        f"{sum(c for c, right in tally.values() if right)} right):",
        "",
        "| Answer | Students |",
        "|---|---|",
    ]
    lines += [
        f"| {answer}{' (right)' if right else ''} | {count} |" for answer, (count, right) in rows
    ]
    return "\n".join(lines)


class LessonPlayer:
    def __init__(self, session: LessonHost, lessons: list[Lesson]) -> None:
        self.session = session
        self.lessons = lessons
        self.lesson: Lesson | None = None
        self.step = 0
        self._lock = threading.RLock()
        self._setting_menu = False
        self.paused = False
        self._pause_modal: viser.GuiModalHandle | None = None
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
            self.pause = gui.add_button(
                PAUSE, visible=session.is_teacher, hint="Freeze every student's page, or free it"
            )
            self.large_text = gui.add_checkbox(
                "Large text", False, hint="Bigger lesson text and headings, for a projector"
            )
            self.large_text_style = gui.add_html(LARGE_TEXT_CSS, visible=False)
            self.heading = gui.add_markdown("")
            self.progress = gui.add_progress_bar(0.0, visible=False)
            self.text = gui.add_markdown("")
            self.try_this = gui.add_markdown("")
            self.question = gui.add_markdown("")
            self.reveal = gui.add_button("Show the answer", visible=False)
            self.answer = gui.add_markdown("", visible=False)
            self.exercise = ExercisePanel(gui)
            self.class_answers = gui.add_markdown("", visible=False)
            self.moves = gui.add_button_group("Steps", ("Prev", "Next"), visible=False)
        self.menu.on_update(lambda _event: self._menu_changed())
        self.reveal.on_click(lambda _event: self._unless_paused(self._reveal))
        self.moves.on_click(lambda event: self._unless_paused(self._move, event.target.value))
        self.explore.on_update(lambda _event: self._explore_changed())
        self.exercise.check.on_click(lambda _event: self._unless_paused(self._check))
        self.pause.on_click(lambda _event: self.session.pause_students(not self.paused))
        self.large_text.on_update(lambda _event: self._large_text_changed())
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

    @property
    def frozen(self) -> bool:
        """A student's page while the teacher has paused the class: its controls do nothing
        (the modal covers them; a message sent anyway is ignored)."""
        return self.paused and self.session.is_student

    def _unless_paused(self, action, *args) -> None:
        if not self.frozen:
            action(*args)

    def _menu_changed(self) -> None:
        if self._setting_menu:
            return  # our own assignment, not the user's choice
        if self.following or self.frozen:
            self._show_position()  # a following or paused student stays where they are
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
        if self.frozen:
            return
        self._update_controls()
        if self.following:  # re-attached: catch up with the teacher
            lesson_id, step = self.session.teacher_position()
            self.go(lesson_id, step, driven=True)

    def _reveal(self) -> None:
        self.answer.visible = True
        self.reveal.visible = False

    def _check(self) -> None:
        verdict = self.exercise.judge()
        if verdict is not None and self.lesson is not None:
            self.session.answered(self.lesson.id, self.step, verdict)

    # -- the classroom --------------------------------------------------------------------------

    def class_answers_changed(self, lesson_id: str | None, step: int) -> None:
        """A student checked an answer: the teacher's table follows, if it is this step's."""
        lesson = self.lesson
        if lesson is not None and (lesson.id, self.step) == (lesson_id, step):
            self._draw_class_answers()

    def _draw_class_answers(self) -> None:
        lesson = self.lesson
        shown = (
            self.session.is_teacher
            and lesson is not None
            and lesson.steps[self.step].exercise is not None
        )
        if shown:
            self.class_answers.content = class_answers_text(
                self.session.class_answers(lesson.id, self.step)
            )
        self.class_answers.visible = shown

    def set_paused(self, paused: bool) -> None:
        """The teacher paused or resumed the class: a student's page shows it and stops
        responding; the teacher's button says what pressing it does next."""
        with self._lock:
            self.paused = paused
            self.pause.label = RESUME if paused else PAUSE
            if not self.session.is_student:
                return
            if paused and self._pause_modal is None:
                gui = self.session.client.gui
                self._pause_modal = gui.add_modal(PAUSED_TITLE)
                with self._pause_modal:
                    gui.add_markdown(
                        "The teacher has paused the class: look at the front. This page "
                        "comes back as soon as the teacher resumes."
                    )
            elif not paused and self._pause_modal is not None:
                self._pause_modal.close()
                self._pause_modal = None

    def _large_text_changed(self) -> None:
        with self.session.client.atomic():
            self.large_text_style.visible = self.large_text.value
            self._draw_heading()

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
            self.exercise.show(None)
            self.class_answers.visible = False
            return
        step = lesson.steps[self.step]
        count = len(lesson.steps)
        self.answer.visible = False  # the last step's, revealed or not, goes first
        self._draw_heading()
        self.progress.value = round(100.0 * (self.step + 1) / count, 1)
        self.text.content = render(step.text)
        self.try_this.content = f"**Try this:** {render(step.try_this)}" if step.try_this else ""
        self.question.content = f"**Question:** {render(step.question)}" if step.question else ""
        self.answer.content = f"**Answer:** {render(step.answer)}" if step.answer else ""
        self.reveal.visible = bool(step.answer)
        self.exercise.show(step.exercise)
        self._draw_class_answers()

    def _draw_heading(self) -> None:
        lesson = self.lesson
        if lesson is None:
            return
        title = f"Step {self.step + 1} of {len(lesson.steps)}: {lesson.steps[self.step].title}"
        # a heading of its own on the projector, bold text beside the controls otherwise
        self.heading.content = f"### {title}" if self.large_text.value else f"**{title}**"

    def _apply_step(self) -> None:
        step = self.lesson.steps[self.step]
        view = self.session.show(step.view)
        view.apply_settings(step.settings, step.options)

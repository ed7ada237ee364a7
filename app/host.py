"""What the parts of a browser's page need from the session that holds them.

A view, the lesson player and the classroom are typed against these protocols, not against
`app.session.ClientSession` (which satisfies all three), so none of them imports the session
or the server, and the app's imports stay free of cycles.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import viser

    from app.framing import Shot
    from app.lessons import Verdict
    from tl_core.runs import RunManager


class ViewHost(Protocol):
    """What a view needs from its browser's session."""

    client: viser.ClientHandle
    manager: RunManager  # the runs the view binds to
    shared: viser.ViserServer | None  # its server-level scene holds what browsers share

    def wait_for_shipped_runs(self, timeout: float) -> bool:
        """Wait until the shipped checkpoints are in the store (at most `timeout` seconds)."""
        ...

    def may_start(self, kind: str, fresh_runs: int) -> tuple[bool, str]:
        """Whether this browser may start `fresh_runs` new runs of `kind`, and if not, why."""
        ...

    def started(self, fresh_runs: int) -> None:
        """Count runs this browser started."""
        ...

    def frame(self, shot: Shot) -> None:
        """Fit the browser's camera to `shot` (again when its window changes size)."""
        ...

    def portrait(self) -> bool:
        """Whether the browser's canvas is taller than wide (a phone's)."""
        ...

    def reframe(self, shot: Shot) -> None:
        """The view's content changed: fit the camera again, unless the user moved it."""
        ...


class ShownView(Protocol):
    """What the lesson player does with the view a step opens."""

    def apply_settings(self, settings: dict[str, Any], options: dict[str, Any]) -> None: ...


class LessonHost(Protocol):
    """What the lesson player needs from its browser's session."""

    client: viser.ClientHandle
    is_teacher: bool
    is_student: bool

    def show(self, view_id: str) -> ShownView: ...

    def teacher_position(self) -> tuple[str | None, int]:
        """The classroom's lesson and step, as the teacher left them."""
        ...

    def lead_students(self, lesson_id: str | None, step: int) -> None:
        """The teacher moved: bring the following students to this lesson and step."""
        ...

    def answered(self, lesson_id: str, step: int, verdict: Verdict) -> None:
        """This browser checked its answer to a step's exercise (a student's counts)."""
        ...

    def class_answers(self, lesson_id: str, step: int) -> dict[str, tuple[int, bool]]:
        """The students' answers to a step's exercise: answer -> (how many, whether right)."""
        ...

    def pause_students(self, paused: bool) -> None:
        """The teacher pauses (or resumes) every student's page."""
        ...


class ClassroomMember(Protocol):
    """What the classroom needs from each browser's session."""

    is_teacher: bool
    is_student: bool
    runs_started: int

    def follow_teacher(self, lesson_id: str | None, step: int) -> None:
        """Show the teacher's lesson and step, unless this browser explores on its own."""
        ...

    def class_answers_changed(self, lesson_id: str, step: int) -> None:
        """A student answered this step's exercise (the teacher's table follows)."""
        ...

    def set_paused(self, paused: bool) -> None:
        """The teacher paused or resumed the class."""
        ...

"""Classroom mode: one teacher leads the lesson, every student's browser follows.

The teacher is whoever opens the teacher link that `tl serve --classroom` prints: it points
the page's websocket at `/teacher/<token>`, a random token compared in constant time and never
logged. Students open the plain address. Only the teacher starts PPO runs (they take minutes
and all the CPU); students may start tabular runs, within a quota per browser.

The teacher sees how many students gave each answer to the current step's exercise (each
student's latest answer counts once, and no names are kept), and can pause every student's
page and resume it.
"""

from __future__ import annotations

import hmac
import secrets
import threading
import urllib.parse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from app.host import ClassroomMember
    from app.lessons import Verdict

DEFAULT_STUDENT_QUOTA = 40  # new tabular runs per student browser


class Classroom:
    def __init__(
        self, token: str | None = None, student_quota: int = DEFAULT_STUDENT_QUOTA
    ) -> None:
        self.token = token or secrets.token_urlsafe(24)
        self.student_quota = student_quota
        self.position: tuple[str | None, int] = (None, 0)
        self.paused = False
        self._sessions: list[ClassroomMember] = []
        # (lesson id, step) -> each student's latest answer, keyed by an anonymous number
        self._answers: dict[tuple[str, int], dict[int, Verdict]] = {}
        self._lock = threading.Lock()

    @property
    def teacher_path(self) -> str:
        return f"/teacher/{self.token}"

    def is_teacher_path(self, path: str | None) -> bool:
        if not path:
            return False
        return hmac.compare_digest(path.encode(), self.teacher_path.encode())

    def teacher_link(self, host: str, port: int) -> str:
        socket_url = f"ws://{host}:{port}{self.teacher_path}"
        return f"http://{host}:{port}/?websocket={urllib.parse.quote(socket_url, safe='')}"

    def join(self, session: ClassroomMember) -> None:
        with self._lock:
            self._sessions.append(session)

    def leave(self, session: ClassroomMember) -> None:
        with self._lock:
            if session in self._sessions:
                self._sessions.remove(session)

    def teacher_moved(self, lesson_id: str | None, step: int) -> None:
        """Bring every following student to the teacher's lesson and step."""
        with self._lock:
            self.position = (lesson_id, step)
            students = [s for s in self._sessions if s.is_student]
        for student in students:
            try:
                student.follow_teacher(lesson_id, step)
            except Exception:  # one broken browser must not stop the others
                continue

    def record_answer(
        self, student: ClassroomMember, lesson_id: str, step: int, verdict: Verdict
    ) -> None:
        """Count a student's answer (their latest replaces an earlier one); tell the teacher."""
        with self._lock:
            self._answers.setdefault((lesson_id, step), {})[id(student)] = verdict
            teachers = [s for s in self._sessions if s.is_teacher]
        self._tell(teachers, lambda teacher: teacher.class_answers_changed(lesson_id, step))

    def tally(self, lesson_id: str, step: int) -> dict[str, tuple[int, bool]]:
        """Answer -> (how many students gave it, whether it is right)."""
        with self._lock:
            verdicts = list(self._answers.get((lesson_id, step), {}).values())
        counts: dict[str, tuple[int, bool]] = {}
        for verdict in verdicts:
            count, _ = counts.get(verdict.given, (0, verdict.right))
            counts[verdict.given] = (count + 1, verdict.right)
        return counts

    def set_paused(self, paused: bool) -> None:
        """Pause or resume every student's page (the teachers' buttons follow)."""
        with self._lock:
            self.paused = paused
            sessions = list(self._sessions)
        self._tell(sessions, lambda session: session.set_paused(paused))

    @staticmethod
    def _tell(sessions: list[ClassroomMember], message) -> None:
        for session in sessions:
            try:
                message(session)
            except Exception:  # one broken browser must not stop the others
                continue

    def may_start(self, session: ClassroomMember, kind: str, fresh_runs: int) -> tuple[bool, str]:
        if session.is_teacher or fresh_runs == 0:
            return True, ""
        if self.paused:  # the modal covers the page; a click that reaches Train anyway
            return False, "the teacher has paused the class"
        if kind == "ppo":
            return False, (
                "in the classroom only the teacher starts PPO runs; what is stored is shown"
            )
        if session.runs_started + fresh_runs > self.student_quota:
            return False, (
                f"this browser has started {session.runs_started} runs; the "
                f"classroom allows {self.student_quota}"
            )
        return True, ""

"""One browser: its own page, view and toggles, rebuilt when it reconnects.

The session is the host its views, its lesson player and the classroom see (the protocols of
`app.host`); of the server that holds it, it needs only what `Server` names.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from app.guard import guard_client
from app.lesson_player import LessonPlayer
from app.views import VIEWS, load_view, view_title

if TYPE_CHECKING:
    import viser

    from app.classroom import Classroom
    from app.views.base import View
    from tl_core.runs import RunManager


log = logging.getLogger(__name__)


class Server(Protocol):
    """What a session needs from the dashboard's server (`app.server.Dashboard`)."""

    manager: RunManager
    classroom: Classroom | None
    max_active_runs: int  # runs queued or training at once, from all browsers together
    static_ready: threading.Event  # set once the shipped checkpoints are in the store


class ClientSession:
    def __init__(
        self, dashboard: Server, client: viser.ClientHandle, is_teacher: bool = False
    ) -> None:
        self.dashboard = dashboard
        self.client = client
        self.manager = dashboard.manager
        self.classroom = dashboard.classroom
        self.is_teacher = self.classroom is not None and is_teacher
        self.is_student = self.classroom is not None and not is_teacher
        self.runs_started = 0
        self.views: dict[str, View] = {}
        self.current: str | None = None
        self.player: LessonPlayer | None = None
        self._lock = threading.RLock()
        guard_client(client, self.notify)
        # The page gets its controls only once each has its callback: a control sent before
        # that could be changed by a quick client (or a busy server) with nobody listening.
        with client.atomic():
            self._build()
        if self.classroom is not None:
            self.classroom.join(self)
            if self.is_student:  # start where the teacher is
                lesson_id, step = self.teacher_position()
                if lesson_id is not None:
                    self.follow_teacher(lesson_id, step)

    def _build(self) -> None:
        gui = self.client.gui
        gui.configure_theme(control_width="large", dark_mode=False, show_logo=False)
        gui.main_panel.dock_right()
        gui.add_markdown(
            "## Time limits in RL\nPardo et al., ICML 2018: time-awareness (TA) "
            "for time-limited tasks, partial-episode bootstrapping (PEB) for "
            "time-unlimited ones."
        )
        self.player = LessonPlayer.with_shipped_lessons(self)
        self.titles = {view_id: view_title(view_id) for view_id in VIEWS}
        self.picker = gui.add_dropdown(
            "View", list(self.titles.values()), initial_value=self.titles[next(iter(VIEWS))]
        )
        self.picker.on_update(lambda _event: self.show_title(self.picker.value))
        self.show(next(iter(VIEWS)))

    def show_title(self, title: str) -> None:
        for view_id, known in self.titles.items():
            if known == title:
                with contextlib.suppress(Exception):  # reported to the browser by show()
                    self.show(view_id)
                return

    def show(self, view_id: str) -> View:
        if view_id not in VIEWS:
            raise KeyError(view_id)
        with self._lock:
            if self.current is not None and self.current != view_id:
                self.views[self.current].set_visible(False)
            first_time = view_id not in self.views
            if first_time:
                try:
                    with self.client.atomic():  # its controls arrive with their callbacks
                        self.views[view_id] = load_view(view_id)(self)
                except Exception as error:
                    log.exception("cannot build the view %s", view_id)
                    self.client.add_notification(
                        "This view cannot be shown",
                        f"{type(error).__name__}: {error}",
                        color="red",
                        auto_close_seconds=10.0,
                    )
                    if self.current is not None:
                        self.views[self.current].set_visible(True)
                        self.picker.value = self.titles[self.current]
                    raise
            view = self.views[view_id]
            self.current = view_id
            view.set_visible(True)
            if self.titles[view_id] != self.picker.value:
                self.picker.value = self.titles[view_id]
        if first_time:
            view.request_runs()
        return view

    def notify(self, title: str, body: str) -> None:
        with contextlib.suppress(Exception):  # the browser may have gone
            self.client.add_notification(title, body, color="red", auto_close_seconds=10.0)

    def look_at(self, target: Sequence[float], position: Sequence[float]) -> None:
        """Point this browser's camera at `target` from `position` (world coordinates)."""
        camera = self.client.camera
        camera.position = tuple(float(x) for x in position)
        camera.look_at = tuple(float(x) for x in target)

    def may_start(self, kind: str, fresh_runs: int) -> tuple[bool, str]:
        """Whether this browser may start `fresh_runs` new runs: the server's limit on runs
        queued or training at once holds for everyone; a classroom restricts students more."""
        if fresh_runs == 0:
            return True, ""
        limit = self.dashboard.max_active_runs
        active = self.manager.active_runs()
        if active + fresh_runs > limit:
            return False, (
                f"the server has {active} runs queued or training and allows {limit} at once; "
                "try again when some have finished"
            )
        if self.classroom is None:
            return True, ""
        return self.classroom.may_start(self, kind, fresh_runs)

    def started(self, fresh_runs: int) -> None:
        self.runs_started += fresh_runs

    def wait_for_shipped_runs(self, timeout: float) -> bool:
        return self.dashboard.static_ready.wait(timeout=timeout)

    # -- the classroom --------------------------------------------------------------------------

    def teacher_position(self) -> tuple[str | None, int]:
        return self.classroom.position if self.classroom is not None else (None, 0)

    def lead_students(self, lesson_id: str | None, step: int) -> None:
        if self.classroom is not None:
            self.classroom.teacher_moved(lesson_id, step)

    def follow_teacher(self, lesson_id: str | None, step: int) -> None:
        player = self.player
        if player is not None and player.following:
            player.go(lesson_id, step, driven=True)

    def close(self) -> None:
        if self.classroom is not None:
            self.classroom.leave(self)
        with self._lock:
            views = list(self.views.values())
            self.views.clear()
        for view in views:
            view.close()

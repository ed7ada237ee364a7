"""One browser: its own page, view and toggles, rebuilt when it reconnects.

The session is the host its views, its lesson player and the classroom see (the protocols of
`app.host`); of the server that holds it, it needs only what `Server` names.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from typing import TYPE_CHECKING, Protocol

from app.camera_fit import CameraFitter
from app.guard import guard_client
from app.lesson_player import LessonPlayer
from app.share_link import LinkState, is_link_path, limits_of, page_url, parse_link
from app.views import VIEWS, load_view, view_title

if TYPE_CHECKING:
    import viser

    from app.classroom import Classroom
    from app.framing import Shot
    from app.lessons import Verdict
    from app.views.base import View
    from tl_core.runs import RunManager


log = logging.getLogger(__name__)


class Server(Protocol):
    """What a session needs from the dashboard's server (`app.server.Dashboard`)."""

    manager: RunManager
    classroom: Classroom | None
    max_active_runs: int  # runs queued or training at once, from all browsers together
    static_ready: threading.Event  # set once the shipped checkpoints are in the store
    server: viser.ViserServer  # the browsers' server: its server-level scene is shared


class ClientSession:
    def __init__(
        self,
        dashboard: Server,
        client: viser.ClientHandle,
        is_teacher: bool = False,
        path: str | None = None,
        host: str = "127.0.0.1:8080",
    ) -> None:
        """`path`: the page's websocket path (a shared link's carries a view and its
        settings); `host`: where the browser reached the server, for the links it shares."""
        self.dashboard = dashboard
        self.host = host
        self.client = client
        self.manager = dashboard.manager
        self.shared = dashboard.server
        self.classroom = dashboard.classroom
        self.is_teacher = self.classroom is not None and is_teacher
        self.is_student = self.classroom is not None and not is_teacher
        self.runs_started = 0
        self.views: dict[str, View] = {}
        self.current: str | None = None
        self.player: LessonPlayer | None = None
        self._lock = threading.RLock()
        guard_client(client, self.notify)
        self.camera_fitter = CameraFitter(client)
        # The page gets its controls only once each has its callback: a control sent before
        # that could be changed by a quick client (or a busy server) with nobody listening.
        link, problems = self._read_link(path)
        with client.atomic():
            self._build(link.view if link else next(iter(VIEWS)))
        if link is not None:
            self.open_link(link, problems)
        if self.classroom is not None:
            self.classroom.join(self)
            if self.is_student:  # start where the teacher is
                lesson_id, step = self.teacher_position()
                if lesson_id is not None:
                    self.follow_teacher(lesson_id, step)
            if self.classroom.paused:
                self.set_paused(True)

    def _build(self, first_view: str) -> None:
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
        self.share_button = gui.add_button(
            "Share link", hint="A link that reopens this view with its settings"
        )
        self.share_text = gui.add_text("Link", "", visible=False)
        self.share_button.on_click(lambda _event: self.share())
        self.show(first_view)

    # -- shared links -----------------------------------------------------------------------------

    def _read_link(self, path: str | None) -> tuple[LinkState | None, list[str]]:
        if not is_link_path(path):
            return None, []
        from app.lessons import load_lessons

        lessons = {lesson.id: len(lesson.steps) for lesson in load_lessons().lessons}
        return parse_link(
            path or "", VIEWS, lambda view: limits_of(load_view(view)), lessons, next(iter(VIEWS))
        )

    def link_state(self) -> LinkState:
        """Where this browser is: its view, that view's settings, its lesson and step."""
        view = self.views[self.current or next(iter(VIEWS))]
        player = self.player
        lesson = player.lesson if player is not None else None
        return LinkState(
            view.id,
            view.current_settings(),
            None if lesson is None else lesson.id,
            player.step if player is not None and lesson is not None else 0,
        )

    def share(self) -> str:
        url = page_url(self.host, self.link_state())
        self.share_text.value = url
        self.share_text.visible = True
        return url

    def open_link(self, link: LinkState, problems: list[str]) -> None:
        """Go to a shared link's lesson step, then its view and settings."""
        try:
            if link.lesson is not None and self.player is not None:
                self.player.go(link.lesson, link.step)
            view = self.show(link.view)
            if link.settings:
                view.apply_settings(link.settings, {})
        except Exception as error:  # a link must never take the page down
            log.exception("cannot open the link")
            problems = [*problems, f"{type(error).__name__}: {error}"]
        if problems:
            with contextlib.suppress(Exception):
                self.client.add_notification(
                    "Some of the link's values cannot be used: defaults are shown",
                    "; ".join(problems),
                    color="yellow",
                    auto_close_seconds=20.0,
                )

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

    def frame(self, shot: Shot) -> None:
        """Fit this browser's camera to `shot`, and again when its window changes size."""
        self.camera_fitter.frame(shot)

    def portrait(self) -> bool:
        """Whether this browser's canvas is taller than wide (a phone's)."""
        return self.camera_fitter.portrait

    def reframe(self, shot: Shot) -> None:
        """The view's content changed: fit the camera again, unless the user moved it."""
        self.camera_fitter.reframe(shot)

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

    def answered(self, lesson_id: str, step: int, verdict: Verdict) -> None:
        if self.classroom is not None and self.is_student:
            self.classroom.record_answer(self, lesson_id, step, verdict)

    def class_answers(self, lesson_id: str, step: int) -> dict[str, tuple[int, bool]]:
        return self.classroom.tally(lesson_id, step) if self.classroom is not None else {}

    def pause_students(self, paused: bool) -> None:
        if self.classroom is not None and self.is_teacher:
            self.classroom.set_paused(paused)

    def class_answers_changed(self, lesson_id: str, step: int) -> None:
        if self.player is not None:
            self.player.class_answers_changed(lesson_id, step)

    def set_paused(self, paused: bool) -> None:
        if self.player is not None:
            self.player.set_paused(paused)

    def close(self) -> None:
        if self.classroom is not None:
            self.classroom.leave(self)
        with self._lock:
            views = list(self.views.values())
            self.views.clear()
        for view in views:
            view.close()

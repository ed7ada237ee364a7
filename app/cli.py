"""The `tl` command: tl_core's commands plus `tl serve`, the dashboard."""

from __future__ import annotations

import argparse
import socket
import sys
from collections.abc import Sequence
from pathlib import Path

from tl_core.cli import main as core_cli
from tl_core.cli.common import UsageError

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
SWITCH_INTERVAL = 0.0005  # seconds a thread holds the interpreter before it lets another run


def add_serve(commands, parser_class) -> None:
    serve = commands.add_parser("serve", help="the dashboard, in the browser")
    serve.add_argument(
        "--host",
        default="127.0.0.1",
        help="the address to listen on (default 127.0.0.1: this machine only)",
    )
    serve.add_argument("--port", type=int, default=8080)
    serve.add_argument("--store", help="the run store (default: runs.sqlite in the data dir)")
    serve.add_argument("--workers", type=int, help="training worker processes (default: cores)")
    serve.add_argument("--executor", choices=("local", "ray"), default="local")
    serve.add_argument("--ray-address", help="join this Ray cluster (default: start one)")
    serve.add_argument(
        "--classroom",
        action="store_true",
        help="a teacher leads, students follow (prints the teacher link)",
    )
    serve.add_argument(
        "--max-active-runs",
        type=int,
        default=None,
        help="runs queued or training at once, all browsers together (default 200)",
    )
    serve.add_argument(
        "--student-quota",
        type=int,
        default=None,
        help="new tabular runs each student browser may start (classroom)",
    )


def cmd_serve(args: argparse.Namespace, emit) -> int:
    from app.server import DEFAULT_MAX_ACTIVE_RUNS, Dashboard

    if not 0 < args.port < 65536:
        raise UsageError(f"--port must be in 1..65535, got {args.port}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    classroom = make_classroom(args)
    max_active = DEFAULT_MAX_ACTIVE_RUNS if args.max_active_runs is None else args.max_active_runs
    if max_active < 1:
        raise UsageError(f"--max-active-runs must be at least 1, got {max_active}")
    if args.host not in LOCAL_HOSTS and classroom is None:
        print(
            f"tl: warning: listening on {args.host}: anyone who can reach this machine can use "
            "the dashboard and start runs; --classroom keeps PPO runs to the teacher and "
            "limits what each browser may start",
            file=sys.stderr,
        )
    # Two threads take turns at the interpreter's lock all the time: the players' clock and the
    # event loop that sends every frame to every browser. At the default 5 ms turns, a send
    # that gave the lock up waits for the clock's turn to end: a classroom's frames then
    # queue behind each other. Shorter turns keep both moving.
    sys.setswitchinterval(SWITCH_INTERVAL)
    try:
        dashboard = Dashboard(
            host=args.host,
            port=args.port,
            store=args.store,
            workers=args.workers,
            executor=args.executor,
            ray_address=args.ray_address,
            classroom=classroom,
            max_active_runs=max_active,
        )
    except OSError as error:
        raise UsageError(f"cannot listen on {args.host}:{args.port}: {error}") from None
    try:  # from here on, Ctrl-C is how the server is meant to stop
        print(f"Time limits in RL: open {dashboard.url}", flush=True)
        if classroom is not None:
            host = dashboard.host
            if host in ("0.0.0.0", "::", ""):
                host = socket.gethostname()
            print(f"Students: http://{host}:{dashboard.port}", flush=True)
            link = classroom.teacher_link(host, dashboard.port)
            print(f"Teacher (keep this link to yourself): {link}", flush=True)
        dashboard.wait()
    except KeyboardInterrupt:
        print("stopping", file=sys.stderr)
    finally:
        dashboard.stop()
    return 0


def make_classroom(args: argparse.Namespace):
    if not args.classroom:
        if args.student_quota is not None:
            raise UsageError("--student-quota needs --classroom")
        return None
    from app.classroom import DEFAULT_STUDENT_QUOTA, Classroom

    quota = DEFAULT_STUDENT_QUOTA if args.student_quota is None else args.student_quota
    if quota < 0:
        raise UsageError(f"--student-quota must be at least 0, got {quota}")
    return Classroom(student_quota=quota)


def add_lessons(commands, parser_class) -> None:
    lessons = commands.add_parser("lessons", help="the guided lessons")
    lessons.add_argument("--dir", help="a lessons directory (default: the shipped lessons)")
    lessons.add_argument("--json", action="store_true")


def cmd_lessons(args: argparse.Namespace, emit) -> int:
    from app.lessons import load_lessons

    if args.dir is not None and not Path(args.dir).is_dir():
        raise UsageError(f"no lessons directory {args.dir}")
    loaded = load_lessons(args.dir)
    for error in loaded.errors:
        print(f"tl: {error}", file=sys.stderr)
    rows = [lesson.as_dict() for lesson in loaded.lessons]
    text = "\n".join(
        f"{i + 1}. {lesson.title} ({len(lesson.steps)} steps) [{lesson.id}]"
        for i, lesson in enumerate(loaded.lessons)
    )
    emit(rows, text or "no lessons")
    return 1 if loaded.errors else 0


def add_commands(commands, parser_class) -> None:
    add_serve(commands, parser_class)
    add_lessons(commands, parser_class)


EXTENSION = (add_commands, {"serve": cmd_serve, "lessons": cmd_lessons})


def main(argv: Sequence[str] | None = None) -> int:
    return core_cli.main(argv, extensions=[EXTENSION])


if __name__ == "__main__":
    raise SystemExit(main())

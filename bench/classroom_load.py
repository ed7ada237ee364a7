"""Benchmark: a classroom of clients on the Hopper scene of a real `tl serve`, while PPO trains.

Each client speaks viser's websocket protocol (tests/viser_client.py), opens the Hopper photo
finish and counts the frames that move it; a few real headless Chromium pages do the same
(`--browsers`). A PPO run trains in the same store meanwhile (`tl train hopper`). For each
number of clients it prints the pose updates per second each client received (min, median),
the server process's CPU and the errors. The baseline is the same measure with one client.

    python bench/classroom_load.py [--clients 1,10,30] [--seconds 20] [--browsers 2]
                                   [--per-process 10]
    python bench/classroom_load.py --clients 30 --soak 600     # a 10-minute soak
    python bench/classroom_load.py --clients 10 --seconds 5 --browsers 1 --check   # CI's

The protocol clients run in processes of `--per-process` clients each, so that decoding what
they receive is not what limits them on a small machine (the CPU of those processes is
printed too: the machine also runs the server, the training and the browsers).

Goal: 30 clients at 40 or more updates per second each.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.dashboard_support import ServeProcess, choose_view, launch_chromium  # noqa: E402
from tests.viser_client import ProtocolClient  # noqa: E402

VIEW = "Hopper photo finish (Fig. 5)"
PREFIX = "/views/photo-finish"


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def classroom(url: str, clients: int, seconds: float, warmup: float) -> list[dict]:
    pupils = [ProtocolClient(url, watch=PREFIX) for _ in range(clients)]
    await asyncio.gather(*(pupil.connect() for pupil in pupils))
    asked = time.monotonic()
    await asyncio.gather(*(pupil.set("View", VIEW) for pupil in pupils))
    deadline = asked + 60  # every scene is playing before the measure starts
    while any(not pupil.watched for pupil in pupils) and time.monotonic() < deadline:
        await asyncio.gather(*(pupil.receive(0.5) for pupil in pupils))
    first = [pupil.watched[0] - asked if pupil.watched else None for pupil in pupils]
    await asyncio.gather(*(pupil.receive(warmup) for pupil in pupils))
    start = time.monotonic()
    await asyncio.gather(*(pupil.receive(seconds) for pupil in pupils))
    results = [
        {
            "updates_per_second": pupil.updates_per_second(PREFIX, start),
            "first_frame_seconds": wait,
            "errors": pupil.errors + ([] if wait is not None else ["no frame within 60 s"]),
        }
        for pupil, wait in zip(pupils, first, strict=True)
    ]
    await asyncio.gather(*(pupil.close() for pupil in pupils))
    return results


def browsers_rate(url: str, count: int, seconds: float, warmup: float, out: list) -> None:
    if count == 0:
        return
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        pages, counts = [], []
        for _ in range(count):
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            frames: list[float] = []
            page.on(
                "websocket",
                lambda ws, frames=frames: ws.on(
                    "framereceived", lambda _payload, frames=frames: frames.append(time.monotonic())
                ),
            )
            page.goto(url)
            page.get_by_role("combobox", name="View").wait_for(timeout=30_000)
            choose_view(page, VIEW)
            pages.append(page)
            counts.append(frames)
        # The sync API hands events to listeners only while it waits: wait through it.
        pages[0].wait_for_timeout(warmup * 1000)
        start = time.monotonic()
        pages[0].wait_for_timeout(seconds * 1000)
        for frames in counts:
            window = [t for t in frames if start <= t <= start + seconds]
            out.append(len(window) / seconds)
        browser.close()


def pupils_process(url: str, clients: int, seconds: float, warmup: float) -> None:
    """One process of the classroom: its results as JSON on stdout, with its own CPU."""
    results = asyncio.run(classroom(url, clients, seconds, warmup))
    times = os.times()
    print(json.dumps({"results": results, "cpu": times.user + times.system}))


def classroom_in_processes(
    url: str, clients: int, seconds: float, warmup: float, per_process: int
) -> tuple[list[dict], float]:
    """The clients spread over processes; their results and the CPU seconds they used."""
    sizes = [per_process] * (clients // per_process)
    if clients % per_process:
        sizes.append(clients % per_process)
    processes = [
        subprocess.Popen(
            [
                sys.executable,
                __file__,
                *("--pupils", str(size), "--url", url),
                *("--seconds", str(seconds), "--warmup", str(warmup)),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        for size in sizes
    ]
    results, cpu = [], 0.0
    for process in processes:
        out, _ = process.communicate(timeout=seconds + warmup + 120)
        report = json.loads(out)
        results += report["results"]
        cpu += report["cpu"]
    return results, cpu


def measure(
    serve: ServeProcess,
    clients: int,
    browsers: int,
    seconds: float,
    per_process: int,
    warmup: float = 5.0,
) -> dict:
    pid = serve.process.pid
    browser_rates: list[float] = []
    thread = threading.Thread(
        target=browsers_rate, args=(serve.url, browsers, seconds, warmup + 3, browser_rates)
    )
    thread.start()
    cpu_before, wall_before = cpu_seconds(pid), time.monotonic()
    results, client_cpu = classroom_in_processes(serve.url, clients, seconds, warmup, per_process)
    wall = time.monotonic() - wall_before
    cpu = (cpu_seconds(pid) - cpu_before) / wall
    thread.join()
    rates = [r["updates_per_second"] for r in results]
    errors = [e for r in results for e in r["errors"]]
    return {
        "clients": clients,
        "min": min(rates),
        "median": statistics.median(rates),
        "slowest_first_frame": max(
            (r["first_frame_seconds"] for r in results if r["first_frame_seconds"] is not None),
            default=None,
        ),
        "browsers": browser_rates,
        "server_cpu": cpu,
        "client_cpu": client_cpu / wall,
        "errors": errors,
        "alive": serve.process.poll() is None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", default="1,10,30")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--browsers", type=int, default=2)
    parser.add_argument("--soak", type=float, default=0.0, help="seconds of soak, 0: none")
    parser.add_argument("--per-process", type=int, default=10, help="protocol clients each")
    parser.add_argument("--json", action="store_true")
    parser.add_argument(
        "--check", action="store_true", help="exit 1 on errors, a dead server or no frames (CI)"
    )
    parser.add_argument("--pupils", type=int, help=argparse.SUPPRESS)  # one client process
    parser.add_argument("--url", help=argparse.SUPPRESS)
    parser.add_argument("--warmup", type=float, default=5.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pupils:
        pupils_process(args.url, args.pupils, args.seconds, args.warmup)
        return
    directory = Path(tempfile.mkdtemp(prefix="tl-load-"))
    store = directory / "runs.sqlite"
    serve = ServeProcess(store, workers=1)
    trainer = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tl_core.cli",
            "train",
            "hopper",
            "--steps",
            "5000000",
            "--seeds",
            "1",
            "--store",
            str(store),
            "--workers",
            "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rows = []
    try:
        time.sleep(5)  # the training run gets going
        for count in [int(c) for c in args.clients.split(",")]:
            row = measure(serve, count, args.browsers, args.seconds, args.per_process)
            rows.append(row)
            if not args.json:
                print(
                    f"{count:3d} clients: updates/s per client min {row['min']:5.1f}, median "
                    f"{row['median']:5.1f}; browsers {[round(b, 1) for b in row['browsers']]}; "
                    f"server CPU {row['server_cpu']:.0%}, clients' {row['client_cpu']:.0%}; "
                    f"errors {len(row['errors'])}; "
                    f"server {'up' if row['alive'] else 'DOWN'}",
                    flush=True,
                )
        if args.soak:
            count = max(int(c) for c in args.clients.split(","))
            end = time.monotonic() + args.soak
            while time.monotonic() < end:
                row = measure(serve, count, 0, min(60.0, end - time.monotonic()), args.per_process)
                row["soak"] = True
                rows.append(row)
                if not args.json:
                    print(
                        f"soak, {count} clients: min {row['min']:.1f}, median "
                        f"{row['median']:.1f} updates/s; server CPU {row['server_cpu']:.0%}; "
                        f"errors {len(row['errors'])}",
                        flush=True,
                    )
        trained = trainer.poll() is None
    finally:
        trainer.terminate()
        serve.stop()
    if args.json:
        print(json.dumps(rows))
    else:
        print(f"training ran throughout: {trained}")
    if args.check:
        problems = check(rows, trained)
        for problem in problems:
            print(f"check failed: {problem}", file=sys.stderr)
        raise SystemExit(1 if problems else 0)


def check(rows: list[dict], trained: bool) -> list[str]:
    """What CI's short run asserts: the server stayed up, no client saw an error, every
    client (and browser) got frames and the training kept going. Not the rates: a shared CI
    machine's speed varies, and speed is this benchmark's printout, not a pass mark."""
    problems = []
    for row in rows:
        where = f"{row['clients']} clients"
        if not row["alive"]:
            problems.append(f"{where}: the server died")
        if row["errors"]:
            problems.append(f"{where}: errors {row['errors'][:3]}")
        if row["min"] <= 0 or any(rate <= 0 for rate in row["browsers"]):
            problems.append(f"{where}: a client got no frames")
    if not trained:
        problems.append("the training run stopped")
    return problems


if __name__ == "__main__":
    main()

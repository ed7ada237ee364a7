"""Benchmark: a classroom of clients on the Hopper scene of a real `tl serve`, while PPO trains.

Each client speaks viser's websocket protocol (tests/viser_client.py), opens the Hopper photo
finish and counts the frames that move it; a few real headless Chromium pages do the same
(`--browsers`). A PPO run trains in the same store meanwhile (`tl train hopper`).

    python bench/classroom_load.py [--clients 1,10,30,100] [--seconds 20] [--browsers 2]
    python bench/classroom_load.py --clients 30 --soak 600 --browsers 0 --json   # the soak
    python bench/classroom_load.py --clients 10 --seconds 5 --browsers 1 --check # CI's
    python bench/classroom_load.py --clients 30 --profile /tmp/profiles          # where it goes

One round per number of clients, then (`--soak S`) a fresh set of `--soak-clients` clients
for each minute of S seconds (a minute's window each, their joining on top). Every round and
minute measures over one common window after every client has its first frame and a
warm-up: `--warmup` seconds for a soak minute, and for a round `--warmup-per-client` seconds
per client (at least `--warmup`), since the pages of a crowd that joins at once are still
being built for a while after their first frames (100 pages: over a minute on 2 cores):

- `median_updates_per_s`, `min_updates_per_s`: frames that moved the scene, per client and
  second of the window (a client that stops receiving counts low, not absent);
- `server_cpu_percent` and `server_cpu_ms_per_client_frame`: the server process's CPU over
  the window, in all, and per frame delivered to a client;
- `server_rss_mib` at the window's end, and `errors` (a closed connection, no first frame);
- `pages_saying_busy`: the clients whose page said, at the window's end, that the server
  lowered the frame rate (app/playback/governor.py);

With `--latency N` (default 20; 0: none) one more client toggles the view's "Compare" box N
times during each round of 30 clients or more and times how long the page waits for the
scene to change (its lanes rebuilt): `latency_ms` (median, p95). The baseline is the round
of 1 client. `--profile DIR` samples the server with py-spy over each window and writes the
stacks (DIR/<round>.txt, py-spy's raw format) and the functions that take most of its time.

The protocol clients run in processes of `--per-process` clients each, so that decoding what
they receive is not what limits them on a small machine (their CPU is printed too: the
machine also runs the server, the training and the browsers).

Goals (2 cores, `--browsers 0`): 30 clients at 40 or more updates per second each, at most
0.2 ms of server CPU per client-frame, a soak whose minute 10 is within 10% of minute 1 and
whose RSS grows less than 50 MiB, no errors, 100 clients at 20 or more updates per second
each (or the frame rate lowered evenly, every client at 75% of the median or more, and
every page saying so), a toggle's change on the page within
200 ms (median) and 500 ms (95th percentile) under 30 clients.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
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

from bench.profile_summary import top_functions  # noqa: E402
from tests.dashboard_support import ServeProcess, choose_view, launch_chromium  # noqa: E402
from tests.viser_client import ProtocolClient, said_at  # noqa: E402

VIEW = "Hopper photo finish (Fig. 5)"
PREFIX = "/views/photo-finish"
READY_SECONDS = 90.0  # for every client of a round to get its first frame
LATENCY_TIMEOUT = 5.0  # seconds a toggle may wait for the scene to change
BUSY_NOTE = "the server is busy"  # what a page says when the server lowers the frame rate
PLAYING_NOTE = "*playing:*"  # ... in the view's note on what it plays
EVEN = 0.75  # a rate lowered evenly: every client gets at least this share of the median


# -- the server, sampled ---------------------------------------------------------------------


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


class Sampler:
    """The server's CPU seconds and RSS, sampled every `period` seconds on a thread."""

    def __init__(self, pid: int, period: float = 0.2) -> None:
        self.pid, self.period = pid, period
        self.samples: list[tuple[float, float, float]] = []  # (monotonic, cpu s, rss MiB)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.samples.append((time.monotonic(), cpu_seconds(self.pid), rss_mib(self.pid)))
            except OSError:  # the server is gone: the round says so
                return
            self._stop.wait(self.period)

    def cpu_between(self, start: float, end: float) -> float:
        return self._at(end, 1) - self._at(start, 1)

    def rss_at(self, when: float) -> float:
        return self._at(when, 2)

    def _at(self, when: float, field: int) -> float:
        """A field at `when`, interpolated between the two samples around it."""
        samples = list(self.samples)
        before = [s for s in samples if s[0] <= when] or samples[:1]
        after = [s for s in samples if s[0] >= when] or samples[-1:]
        a, b = before[-1], after[0]
        if b[0] == a[0]:
            return a[field]
        return a[field] + (b[field] - a[field]) * (when - a[0]) / (b[0] - a[0])

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


# -- one process of clients ------------------------------------------------------------------


async def keep_receiving(pupil: ProtocolClient, until: asyncio.Event) -> None:
    while not until.is_set() and not pupil.closed:
        await pupil.receive(0.25)


async def toggle_latencies(probe: ProtocolClient, start: float, end: float, count: int) -> list:
    """Toggle "Compare" up to `count` times in [start, end]; the seconds each took to change
    the probe's scene (None: it did not within LATENCY_TIMEOUT)."""
    await asyncio.sleep(max(0.0, start - time.monotonic()))
    gap = (end - start) / max(count, 1)
    value, latencies = True, []
    for _ in range(count):
        if time.monotonic() + LATENCY_TIMEOUT > end:
            break
        value = not value
        seen = len(probe.reshaped)
        sent = time.monotonic()
        await probe.set("Compare", value)
        while len(probe.reshaped) == seen and time.monotonic() - sent < LATENCY_TIMEOUT:
            await asyncio.sleep(0.002)
        latencies.append(probe.reshaped[seen] - sent if len(probe.reshaped) > seen else None)
        await asyncio.sleep(max(0.0, sent + gap - time.monotonic()))
    return latencies


async def pupils(url: str, count: int, toggles: int) -> None:
    """`count` clients open the view and print "ready"; the parent answers with the window
    (start and end, monotonic seconds); they print what they received in it. With `toggles`,
    the first client is the latency probe instead of a counted one."""
    clients = [
        ProtocolClient(url, watch=PREFIX, listen_for=BUSY_NOTE, listen_in=PLAYING_NOTE)
        for _ in range(count)
    ]
    await asyncio.gather(*(client.connect() for client in clients))
    # a crowd's pages take a while to be built: every client waits for its View control
    await asyncio.gather(*(client.wait_for_gui("View", READY_SECONDS) for client in clients))
    asked = time.monotonic()
    await asyncio.gather(*(client.set("View", VIEW) for client in clients))
    done = asyncio.Event()
    receiving = [asyncio.create_task(keep_receiving(client, done)) for client in clients]
    while any(not c.watched and not c.closed for c in clients):
        if time.monotonic() - asked > READY_SECONDS:
            break
        await asyncio.sleep(0.1)
    first = [c.watched[0] - asked if c.watched else None for c in clients]
    print(json.dumps({"ready": True}), flush=True)
    line = await asyncio.get_running_loop().run_in_executor(None, sys.stdin.readline)
    start, end = (float(x) for x in line.split())
    latencies = await toggle_latencies(clients[0], start, end, toggles) if toggles else []
    await asyncio.sleep(max(0.0, end - time.monotonic()) + 0.2)
    done.set()
    await asyncio.gather(*receiving)
    counted = clients[1:] if toggles else clients
    results = [
        {
            "frames": sum(start <= t <= end for t in client.watched),
            "first_frame_seconds": wait,
            "said_busy": said_at(client.heard, end),
            "errors": client.errors + ([] if wait is not None else ["no frame in time"]),
        }
        for client, wait in zip(counted, first[1:] if toggles else first, strict=True)
    ]
    await asyncio.gather(*(client.close() for client in clients))
    times = os.times()
    print(
        json.dumps({"results": results, "latencies": latencies, "cpu": times.user + times.system}),
        flush=True,
    )


# -- one round -------------------------------------------------------------------------------


def browsers_rate(url: str, count: int, window: list[float], ready: threading.Event, out: list):
    """`count` Chromium pages on the view; the frames per second each got in the window
    (set in `window` once `ready` is set)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        counts = []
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
            page.get_by_role("combobox", name="View").wait_for(timeout=60_000)
            choose_view(page, VIEW)
            counts.append(frames)
        ready.set()
        # The sync API hands events to listeners only while it waits: wait through it.
        while not window:
            page.wait_for_timeout(100)
        start, end = window
        page.wait_for_timeout(max(0.0, end - time.monotonic()) * 1000 + 200)
        out += [sum(start <= t <= end for t in frames) / (end - start) for frames in counts]
        browser.close()


def spawn_pupils(url: str, count: int, toggles: int = 0) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, __file__, "--pupils", str(count), "--url", url, "--toggles", str(toggles)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )


def measure(
    serve: ServeProcess,
    sampler: Sampler,
    clients: int,
    *,
    browsers: int,
    seconds: float,
    per_process: int,
    warmup: float,
    toggles: int,
    profile: Path | None,
    name: str,
) -> dict:
    sizes = [per_process] * (clients // per_process) + (
        [clients % per_process] if clients % per_process else []
    )
    processes = [spawn_pupils(serve.url, size) for size in sizes]
    if toggles:
        processes.append(spawn_pupils(serve.url, 2, toggles))  # the probe, and one more
        sizes.append(1)  # clients counted
    window: list[float] = []
    browser_rates: list[float] = []
    browsers_ready = threading.Event()
    thread = None
    if browsers:
        thread = threading.Thread(
            target=browsers_rate,
            args=(serve.url, browsers, window, browsers_ready, browser_rates),
            daemon=True,
        )
        thread.start()
    for process in processes:
        process.stdout.readline()  # "ready" (or nothing, if it died: its report says so)
    if thread is not None:
        browsers_ready.wait(READY_SECONDS)
    start = time.monotonic() + warmup
    end = start + seconds
    window += [start, end]
    for process in processes:
        try:
            process.stdin.write(f"{start} {end}\n")
            process.stdin.flush()
        except BrokenPipeError:  # it died joining: its clients count as errors below
            pass
    spy = None
    if profile is not None:
        time.sleep(max(0.0, start - time.monotonic()))
        spy = py_spy(serve.process.pid, seconds, profile / f"{name}.txt")
    results, latencies, client_cpu = [], [], 0.0
    for process, size in zip(processes, sizes, strict=True):
        out, _ = process.communicate(timeout=seconds + warmup + READY_SECONDS + 60)
        lines = [line for line in out.splitlines() if line.startswith("{")]
        report = json.loads(lines[-1]) if lines else {}
        failed = {"frames": 0, "first_frame_seconds": None, "errors": ["client process failed"]}
        results += report.get("results", [failed] * size)
        latencies += report.get("latencies", [])
        client_cpu += report.get("cpu", 0.0)
    if thread is not None:
        thread.join(timeout=seconds + 60)
    if spy is not None:
        spy.wait(timeout=60)
    time.sleep(sampler.period * 2)  # a sample after the window's end
    rates = [r["frames"] / seconds for r in results]
    frames = sum(r["frames"] for r in results)
    cpu = sampler.cpu_between(start, end)
    errors = [e for r in results for e in r["errors"]]
    row = {
        "clients": clients,
        "median_updates_per_s": round(statistics.median(rates), 2),
        "min_updates_per_s": round(min(rates), 2),
        "server_cpu_percent": round(100 * cpu / seconds, 1),
        "server_cpu_ms_per_client_frame": round(1000 * cpu / frames, 4) if frames else None,
        "server_rss_mib": round(sampler.rss_at(end), 1),
        "errors": len(errors),
        "error_samples": errors[:3],
        "pages_saying_busy": sum(bool(r.get("said_busy")) for r in results),
        "slowest_first_frame_s": max(
            (r["first_frame_seconds"] for r in results if r["first_frame_seconds"] is not None),
            default=None,
        ),
        "client_cpu_percent": round(100 * client_cpu / (seconds + warmup), 1),
        "browsers_updates_per_s": [round(b, 1) for b in browser_rates],
        "alive": serve.process.poll() is None,
    }
    if toggles:
        row["latency_ms"] = latency_summary(latencies)
    if profile is not None:
        row["profile"] = str(profile / f"{name}.txt")
        row["profile_top"] = top_functions(profile / f"{name}.txt", 12)
    return row


def latency_summary(latencies: list) -> dict:
    times = sorted(1000 * t for t in latencies if t is not None)
    if not times:
        return {"samples": len(latencies), "missed": len(latencies)}
    p95 = times[min(len(times) - 1, round(0.95 * (len(times) - 1)))]
    return {
        "samples": len(latencies),
        "missed": sum(t is None for t in latencies),
        "median": round(statistics.median(times), 1),
        "p95": round(p95, 1),
        "max": round(times[-1], 1),
    }


def py_spy(pid: int, seconds: float, out: Path) -> subprocess.Popen:
    out.parent.mkdir(parents=True, exist_ok=True)
    command = [
        str(Path(sys.executable).with_name("py-spy")),
        "record",
        "--pid",
        str(pid),
        "--duration",
        str(int(seconds)),
    ]
    command += ["--format", "raw", "--nonblocking", "--output", str(out)]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


# -- the benchmark ---------------------------------------------------------------------------


def start_training(store: Path) -> subprocess.Popen:
    command = [sys.executable, "-m", "tl_core.cli", "train", "hopper", "--steps", "5000000"]
    command += ["--seeds", "1", "--store", str(store), "--workers", "1"]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def soak_summary(minutes: list[dict]) -> dict:
    if not minutes:
        return {}
    first, last = minutes[0], minutes[-1]
    return {
        "minutes": len(minutes),
        "decline_percent": round(
            100 * (1 - last["median_updates_per_s"] / first["median_updates_per_s"]), 1
        )
        if first["median_updates_per_s"]
        else None,
        "rss_growth_mib": round(last["server_rss_mib"] - first["server_rss_mib"], 1),
        "errors": sum(m["errors"] for m in minutes),
    }


def goals(rounds: list[dict], soak: list[dict]) -> dict:
    by_clients = {row["clients"]: row for row in rounds}
    verdicts: dict[str, bool] = {}
    if 30 in by_clients:
        row = by_clients[30]
        verdicts["30 clients: at most 0.2 ms of server CPU per client-frame"] = (
            row["server_cpu_ms_per_client_frame"] or 1e9
        ) <= 0.2
        if "latency_ms" in row and "median" in row["latency_ms"]:
            latency = row["latency_ms"]
            verdicts["a toggle reaches the page in 200 ms (median), 500 ms (p95)"] = (
                latency["median"] <= 200 and latency["p95"] <= 500 and latency["missed"] == 0
            )
    if 100 in by_clients:
        row = by_clients[100]
        lowered_evenly = (
            row["pages_saying_busy"] == row["clients"]
            and row["min_updates_per_s"] >= EVEN * row["median_updates_per_s"] > 0
        )
        verdicts["100 clients: each at 20 updates/s, or the rate lowered for all, and said"] = (
            row["min_updates_per_s"] >= 20 or lowered_evenly
        )
    if soak:
        summary = soak_summary(soak)
        verdicts["soak: every minute's median at 40 updates/s or more"] = all(
            m["median_updates_per_s"] >= 40 for m in soak
        )
        verdicts["soak: the last minute within 10% of the first"] = (
            summary["decline_percent"] is not None and summary["decline_percent"] <= 10
        )
        verdicts["soak: RSS grows by less than 50 MiB"] = summary["rss_growth_mib"] < 50
    verdicts["no errors"] = all(row["errors"] == 0 for row in [*rounds, *soak])
    return verdicts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", default="1,10,30,100", help="one round per number")
    parser.add_argument("--seconds", type=float, default=20.0, help="each round's window")
    parser.add_argument("--browsers", type=int, default=2)
    parser.add_argument("--soak", type=float, default=0.0, help="seconds of soak, 0: none")
    parser.add_argument("--soak-clients", type=int, default=30)
    parser.add_argument("--latency", type=int, default=20, help="toggles per round of 30+")
    parser.add_argument("--per-process", type=int, default=10, help="protocol clients each")
    parser.add_argument("--warmup", type=float, default=5.0)
    parser.add_argument(
        "--warmup-per-client",
        type=float,
        default=0.9,
        help="a round's warm-up: this many seconds per client, at least --warmup",
    )
    parser.add_argument("--profile", type=Path, help="py-spy each window into this folder")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument(
        "--check", action="store_true", help="exit 1 on errors, a dead server or no frames (CI)"
    )
    parser.add_argument("--pupils", type=int, help=argparse.SUPPRESS)  # one client process
    parser.add_argument("--url", help=argparse.SUPPRESS)
    parser.add_argument("--toggles", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pupils:
        asyncio.run(pupils(args.url, args.pupils, args.toggles))
        return
    try:
        counts = [int(c) for c in args.clients.split(",")]
    except ValueError:
        parser.error(f"--clients takes numbers separated by commas, not {args.clients!r}")
    if min(counts) < 1 or args.seconds <= 0 or args.soak < 0 or args.soak_clients < 1:
        parser.error("clients, seconds and soak clients must be positive, soak not negative")
    if args.warmup < 0 or args.warmup_per_client < 0:
        parser.error("the warm-ups must not be negative")
    directory = Path(tempfile.mkdtemp(prefix="tl-load-"))
    store = directory / "runs.sqlite"
    serve = ServeProcess(store, workers=1)
    sampler = Sampler(serve.process.pid)
    trainer = start_training(store)
    rounds: list[dict] = []
    soak: list[dict] = []

    def run(count: int, name: str, seconds: float, browsers: int) -> dict:
        row = measure(
            serve,
            sampler,
            count,
            browsers=browsers,
            seconds=seconds,
            per_process=args.per_process,
            # a round measures a settled class: a crowd's pages are built for a while after
            # every client's first frame; the soak's minutes measure a class that keeps
            # changing, so their windows start soon after the joining
            warmup=args.warmup if name.startswith("soak") else warmup_of(count, args),
            toggles=args.latency if count >= 30 and not name.startswith("soak") else 0,
            profile=args.profile,
            name=name,
        )
        return row

    try:
        time.sleep(5)  # the training run gets going
        for count in counts:
            row = run(count, f"round-{count}", args.seconds, args.browsers)
            rounds.append(row)
            if not args.json:
                print(line_of(row), flush=True)
        # the soak: a minute's window per fresh set of clients, `--soak` seconds of windows in
        # all (each set's joining comes on top)
        for minute in range(1, math.ceil(args.soak / 60) + 1):
            seconds = min(60.0, args.soak - 60 * (minute - 1))
            if seconds >= 5:
                row = run(args.soak_clients, f"soak-{minute:02d}", seconds, 0)
                row["minute"] = minute
                soak.append(row)
                if not args.json:
                    print(f"soak minute {minute}: " + line_of(row), flush=True)
        trained = trainer.poll() is None
    finally:
        trainer.terminate()
        sampler.stop()
        serve.stop()
    report = {
        "rounds": rounds,
        "soak": soak,
        "soak_summary": soak_summary(soak),
        "training_ran_throughout": trained,
        "goals": goals(rounds, soak),
        "machine": {"cpus": os.cpu_count()},
    }
    if args.json:
        print(json.dumps(report))
    else:
        print(f"training ran throughout: {trained}")
        for goal, met in report["goals"].items():
            print(f"{'met' if met else 'MISSED'}: {goal}")
    if args.check:
        problems = check([*rounds, *soak], trained)
        for problem in problems:
            print(f"check failed: {problem}", file=sys.stderr)
        raise SystemExit(1 if problems else 0)


def warmup_of(clients: int, args: argparse.Namespace) -> float:
    return max(args.warmup, args.warmup_per_client * clients)


def line_of(row: dict) -> str:
    latency = row.get("latency_ms", {})
    said = (
        f"; toggle {latency.get('median')} ms median, {latency.get('p95')} p95" if latency else ""
    )
    return (
        f"{row['clients']:3d} clients: updates/s per client min {row['min_updates_per_s']:5.1f}, "
        f"median {row['median_updates_per_s']:5.1f}; "
        f"browsers {row['browsers_updates_per_s']}; server CPU {row['server_cpu_percent']:.0f}%, "
        f"{row['server_cpu_ms_per_client_frame']} ms per client-frame, RSS "
        f"{row['server_rss_mib']:.0f} MiB; clients' CPU {row['client_cpu_percent']:.0f}%; "
        f"pages saying the server is busy {row['pages_saying_busy']}; "
        f"errors {row['errors']}{said}; server {'up' if row['alive'] else 'DOWN'}"
    )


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
            problems.append(f"{where}: errors {row['error_samples']}")
        if row["min_updates_per_s"] <= 0 or any(r <= 0 for r in row["browsers_updates_per_s"]):
            problems.append(f"{where}: a client got no frames")
    if not trained:
        problems.append("the training run stopped")
    return problems


if __name__ == "__main__":
    main()

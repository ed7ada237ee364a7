"""Benchmark: what viser alone costs per client-frame, the floor under `classroom_load.py`.

A bare viser server (no dashboard, no simulation, no policies) holds five batched-mesh nodes
in its server-level scene, as a classroom's shared layer does (four groups of a Hopper scene's
geoms and the countdown bars), and moves all of them `--hz` times a second in one atomic,
flushed block, as the stage's leader does. Protocol clients (tests/viser_client.py) in
processes of their own receive the frames. The server's CPU per frame delivered to a client is
what viser's per-client work costs: each window is serialised, compressed and sent once per
client (`_message_producer` in viser's `infra/_infra.py`).

    python bench/viser_floor.py [--clients 1,10,30] [--seconds 20] [--hz 50] [--nodes 5]

Prints one line per round and, with `--json`, one JSON object. The dashboard's own cost per
client-frame (classroom_load.py) cannot go below this without changing viser.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.dashboard_support import free_port  # noqa: E402
from tests.viser_client import ProtocolClient  # noqa: E402

PREFIX = "/floor"
NODES = 5  # a photo finish's shared layer: four geom groups and the bars
INSTANCES = 8  # instances per node (the bodies of two lanes)


def cpu_seconds() -> float:
    times = os.times()
    return times.user + times.system


async def clients(url: str, count: int, seconds: float) -> None:
    """`count` clients; prints the frames each got in a `seconds` window after a warm-up."""
    pupils = [ProtocolClient(url, watch=PREFIX) for _ in range(count)]
    await asyncio.gather(*(pupil.connect() for pupil in pupils))
    await asyncio.gather(*(pupil.receive(3.0) for pupil in pupils))  # the scene, a warm-up
    print(json.dumps({"ready": True}), flush=True)
    line = await asyncio.get_running_loop().run_in_executor(None, sys.stdin.readline)
    start, end = (float(x) for x in line.split())
    await asyncio.gather(
        *(pupil.receive(max(0.0, end - time.monotonic()) + 0.2) for pupil in pupils)
    )
    frames = [sum(start <= t <= end for t in pupil.watched) for pupil in pupils]
    await asyncio.gather(*(pupil.close() for pupil in pupils))
    print(json.dumps({"frames": frames}), flush=True)


def serve(hz: float, stop: threading.Event, port: int, node_count: int = NODES):
    import viser

    server = viser.ViserServer(port=port, verbose=False)
    box = np.zeros((INSTANCES, 3), dtype=np.float32)
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    faces = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]], dtype=np.uint32)
    wxyzs = np.tile(np.array([1, 0, 0, 0], dtype=np.float32), (INSTANCES, 1))
    nodes = [
        server.scene.add_batched_meshes_simple(
            f"{PREFIX}/group{i}", vertices, faces, batched_wxyzs=wxyzs, batched_positions=box
        )
        for i in range(node_count)
    ]

    def play() -> None:
        period, phase, next_frame = 1.0 / hz, 0.0, time.monotonic()
        while not stop.is_set():
            phase += period
            positions = box + np.float32(np.sin(phase))
            with server.atomic():
                for node in nodes:
                    node.batched_positions = positions
            server.flush()
            next_frame += period
            time.sleep(max(0.0, next_frame - time.monotonic()))

    thread = threading.Thread(target=play, daemon=True)
    thread.start()
    return server, thread


def round_of(url: str, count: int, seconds: float, per_process: int) -> dict:
    sizes = [per_process] * (count // per_process) + (
        [count % per_process] if count % per_process else []
    )
    processes = [
        subprocess.Popen(
            [sys.executable, __file__, "--pupils", str(size), "--url", url],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        for size in sizes
    ]
    for process in processes:
        process.stdout.readline()
    start = time.monotonic() + 2.0
    end = start + seconds
    for process in processes:
        process.stdin.write(f"{start} {end}\n")
        process.stdin.flush()
    time.sleep(max(0.0, start - time.monotonic()))
    cpu_start = cpu_seconds()
    time.sleep(max(0.0, end - time.monotonic()))
    cpu = cpu_seconds() - cpu_start
    frames: list[int] = []
    for process in processes:
        out, _ = process.communicate(timeout=seconds + 60)
        lines = [line for line in out.splitlines() if line.startswith("{")]
        frames += json.loads(lines[-1]).get("frames", []) if lines else []
    delivered = sum(frames)
    return {
        "clients": count,
        "median_updates_per_s": round(statistics.median(frames) / seconds, 1) if frames else 0,
        "server_cpu_percent": round(100 * cpu / seconds, 1),
        "server_cpu_ms_per_client_frame": round(1000 * cpu / delivered, 4) if delivered else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", default="1,10,30")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--hz", type=float, default=50.0)
    parser.add_argument("--per-process", type=int, default=10)
    parser.add_argument("--nodes", type=int, default=NODES, help="nodes moved per frame")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--pupils", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--url", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pupils:
        asyncio.run(clients(args.url, args.pupils, args.seconds))
        return
    try:
        counts = [int(c) for c in args.clients.split(",")]
    except ValueError:
        parser.error(f"--clients takes numbers separated by commas, not {args.clients!r}")
    if min(counts) < 1 or args.seconds <= 0 or args.hz <= 0 or args.nodes < 1:
        parser.error("clients, seconds, hz and nodes must be positive")
    sys.setswitchinterval(0.0005)  # as `tl serve` does
    stop = threading.Event()
    port = free_port()
    server, thread = serve(args.hz, stop, port, args.nodes)
    rows = []
    try:
        for count in counts:
            row = round_of(f"http://127.0.0.1:{port}", count, args.seconds, args.per_process)
            rows.append(row)
            if not args.json:
                print(
                    f"{count:3d} clients: median {row['median_updates_per_s']} updates/s, "
                    f"server CPU {row['server_cpu_percent']}%, "
                    f"{row['server_cpu_ms_per_client_frame']} ms per client-frame",
                    flush=True,
                )
    finally:
        stop.set()
        thread.join(timeout=2)
        server.stop()
    if args.json:
        print(json.dumps({"rounds": rows, "hz": args.hz, "nodes": args.nodes}))


if __name__ == "__main__":
    main()

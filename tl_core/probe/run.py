"""`tl probe` as a function: train a target on the probes, read its values, judge them."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from tl_core.probe.answers import exact_answers
from tl_core.probe.probes import DEFAULT_SEEDS, GAMMA, probe_runs
from tl_core.probe.reading import read_values
from tl_core.probe.result import ProbeResult
from tl_core.probe.settings import ProbeError
from tl_core.probe.targets import resolve_target
from tl_core.probe.verdict import RunEvidence, judge

MIN_SEEDS, MAX_SEEDS = 3, 100
MIN_STEPS, MAX_STEPS = 4, 10_000_000
CHECKPOINT = 0.75  # the values read here and at the end tell whether they still move


def check_counts(steps: int | None, seeds: Sequence[int]) -> None:
    if steps is not None and not MIN_STEPS <= steps <= MAX_STEPS:
        raise ProbeError(f"steps must be in [{MIN_STEPS}, {MAX_STEPS:,}], got {steps:,}")
    if not MIN_SEEDS <= len(seeds) <= MAX_SEEDS:
        raise ProbeError(
            f"a probe needs {MIN_SEEDS} to {MAX_SEEDS} seeds (it compares them), got {len(seeds)}"
        )
    if len(set(seeds)) != len(seeds) or any(seed < 0 for seed in seeds):
        raise ProbeError(f"seeds must be distinct and non-negative, got {list(seeds)}")


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
    """Probe networks are tiny: torch's threads cost far more than they save (ten times the
    time on a busy machine)."""
    try:
        import torch
    except ImportError:
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def probe(
    target_name: str,
    settings: dict[str, Any] | None = None,
    steps: int | None = None,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    probes: Sequence[str] | None = None,
    on_run: Callable[[str], None] | None = None,
) -> ProbeResult:
    """Train `target_name` on each probe run for `steps` steps per seed (its default where
    None) and judge how it treats time limits. `probes` picks probes by name (the constant
    one always runs); `on_run(name)` is called as each run starts."""
    seeds = [int(seed) for seed in seeds]
    check_counts(steps, seeds)
    try:
        runs = probe_runs(None if probes is None else tuple(probes))
    except ValueError as error:
        raise ProbeError(str(error)) from None
    target = resolve_target(target_name, dict(settings or {}))
    steps = target.default_steps if steps is None else steps
    started = time.perf_counter()
    with one_torch_thread():
        evidence = [train_and_read(target, run, steps, seeds, on_run) for run in runs]
    judgement = judge(evidence)
    return ProbeResult(
        target=target.name,
        bootstraps_at_truncation=judgement.bootstraps,
        time_aware=judgement.time_aware,
        verdict=judgement.verdict,
        evidence={e.run.name: e.to_json(judgement.effective.get(e.run.name)) for e in evidence},
        settings=target.settings,
        steps=steps,
        seeds=seeds,
        checks=judgement.checks,
        calibration=judgement.calibration,
        seconds=time.perf_counter() - started,
    )


def train_and_read(target, run, steps: int, seeds: list[int], on_run) -> RunEvidence:
    """Train on one probe run, reading the values at CHECKPOINT and at the end."""
    answers = exact_answers(run, GAMMA, target.lam)
    reason = target.skips(run)
    if reason is not None:
        return RunEvidence(run, tuple(seeds), answers, skipped=reason)
    if on_run is not None:
        on_run(run.name)
    started = time.perf_counter()
    trainee = target.start(run, seeds)
    try:
        first_part = max(1, round(steps * CHECKPOINT))
        trainee.learn(first_part)
        checkpoint = read_values(trainee, run)
        trainee.learn(steps - first_part)
        final = read_values(trainee, run)
    finally:
        trainee.close()
    seconds = time.perf_counter() - started
    return RunEvidence(run, tuple(seeds), answers, checkpoint, final, seconds=seconds)

"""Train the campaign's missing variants and write each one under `static/campaign/` as it
finishes.

A variant is done when `<out>/<experiment>/<variant>.json` holds exactly the run keys today's
code gives it: a change of the numbers (a new `ALGORITHM_VERSIONS` entry, other settings)
makes it stale, and it is trained again. The file has, per run, its agent, seed, key, final
metrics and learning curve; next to it, `policies/` holds each run's final policy (without
its training state) where the experiment ships policies, for the demos and for re-measuring:
`policies/<variant>/<agent>-seed<seed>.pt` (tabular runs: their Q table, `tables/<variant>/`).
"""

from __future__ import annotations

import datetime as dt
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tl_core.campaign.experiments import Experiment, Variant
from tl_core.presets import step_cost
from tl_core.runs.spec import RunSpec, specs_for
from tl_core.runs.store import FINAL_STATUSES
from tl_core.time_limits import Switches

CURVE_KEYS = ("step", "return", "discounted_return", "length", "training_return")
# steps a second of one worker training a group of 10 Hopper seeds (bench/ppo_throughput.py),
# for estimates before the campaign has measured its own
DEFAULT_WORKER_RATE = 7000.0
WRITE_POLL_SECONDS = 5.0  # how often the campaign looks for a variant whose runs all ended

Say = Callable[[str], None]


@dataclass(frozen=True)
class VariantState:
    experiment: Experiment
    variant: Variant
    specs: tuple[RunSpec, ...]
    # "done", "unmeasured" (trained, its claim's evaluations not yet run), "stale" (made by
    # other code or settings) or "missing"
    state: str

    @property
    def steps(self) -> int:
        return sum(int(spec.config["steps"]) for spec in self.specs)


def variant_specs(experiment: Experiment, variant: Variant) -> list[RunSpec]:
    """Every run of a variant, all its agents and seeds, with today's keys."""
    from tl_core.presets import get_preset, resolve

    preset = get_preset(experiment.preset)
    config, _ = resolve(preset, list(variant.overrides))
    return [
        spec
        for agent in experiment.agents_of(variant)
        for spec in specs_for(
            preset.name, preset.kind, config, Switches.parse(agent), experiment.seeds
        )
    ]


def result_path(out: Path, experiment: Experiment, variant: Variant) -> Path:
    return out / experiment.name / f"{variant.name}.json"


def load_result(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, json.JSONDecodeError) as error:
        raise RuntimeError(f"{path} cannot be read: {error}") from None


def states(out: Path, experiments: Sequence[Experiment]) -> list[VariantState]:
    found = []
    for experiment in experiments:
        for variant in experiment.variants:
            specs = tuple(variant_specs(experiment, variant))
            result = load_result(result_path(out, experiment, variant))
            if result is None:
                state = "missing"
            else:
                stored = {run["run_key"] for run in result["runs"]}
                if stored != {spec.key for spec in specs}:
                    state = "stale"
                elif experiment.measure and any("evaluation" not in r for r in result["runs"]):
                    state = "unmeasured"
                else:
                    state = "done"
            found.append(VariantState(experiment, variant, specs, state))
    return found


def run(manager, experiments: Sequence[Experiment], out: Path, say: Say = print) -> list[Path]:
    """Train every variant that is not done (all at once: the manager queues them as seed
    groups, in this order) and write each as soon as all its runs are done, whichever ends
    first."""
    found = states(out, experiments)
    todo = [s for s in found if s.state in ("missing", "stale")]
    for done in (s for s in found if s.state == "done"):
        say(f"{done.experiment.name}/{done.variant.name}: done, skipped")
    started = [start(manager, item, say) for item in todo]
    written = []
    for item in (s for s in found if s.state == "unmeasured"):
        say(f"{_label(item)}: measuring ({item.experiment.measure})")
        written.append(measure_variant(item, out))
        say(f"{_label(item)}: measured, written to {written[-1]}")
    pending = list(zip(todo, started, strict=True))
    for item, run_ids in pending:
        say(f"{_label(item)}: {len(run_ids)} runs, {item.steps:,} steps")
    while pending:
        # whichever variant ends first is written first: one waiting for a long one ahead of
        # it in the queue would keep its results out of static/ (to commit) for hours
        ended = [(i, ids) for i, ids in pending if _ended(manager.wait(ids, timeout=0))]
        if not ended:
            manager.wait([r for _, ids in pending for r in ids], timeout=WRITE_POLL_SECONDS)
            continue
        for item, run_ids in ended:
            pending.remove((item, run_ids))
            path = _write(manager, item, run_ids, out, say)
            if path is not None:
                written.append(path)
    return written


def _ended(statuses: dict[str, str]) -> bool:
    return all(status in FINAL_STATUSES for status in statuses.values())


def _write(manager, item: VariantState, run_ids: list[str], out: Path, say: Say) -> Path | None:
    """Write a variant whose runs have all ended (and measure it): its path, or None when a
    run did not finish."""
    label = _label(item)
    statuses = manager.wait(run_ids, timeout=0)
    failed = [r for r in run_ids if statuses[r] != "done"]
    if failed:
        errors = sorted({str(manager.get(r)["error"]) for r in failed})
        say(f"{label}: {len(failed)} runs did not finish ({'; '.join(errors)}); not written")
        return None
    path = export(manager, item, run_ids, out)
    if item.experiment.measure:
        say(f"{label}: measuring ({item.experiment.measure})")
        measure_variant(item, out)
    say(f"{label}: written to {path}")
    return path


def start(manager, item: VariantState, say: Say = print) -> list[str]:
    """The run of each spec: one stored or under way is reused, one an interrupted campaign
    left failed goes on from its last checkpoint (with the others of its group; of several,
    the one that got furthest), any other is new."""
    from tl_core.checkpoints import CheckpointError, load_checkpoint
    from tl_core.runs.manager import RunManagerError

    run_ids: dict[str, str] = {}
    latest: dict[str, dict[str, int]] = {}  # agent -> run id -> the step it got furthest to
    for spec in item.specs:
        if manager.store.find_reusable(spec.key) is not None:
            continue
        resumable = []
        for run in manager.store.with_key(spec.key):
            if not (
                run["status"] == "failed"
                and run["kind"] == "ppo"
                and run["checkpoint"]
                and run["version"] == spec.version
            ):
                continue
            try:
                step = int(load_checkpoint(run["checkpoint"])["training_state"]["steps"])
            except (CheckpointError, KeyError):
                continue
            resumable.append((step, run["created"], run["id"]))
        if resumable:  # the one that got furthest (the newest of those)
            step, _, run_id = max(resumable)
            latest.setdefault(spec.agent, {})[run_id] = step
            run_ids[spec.key] = run_id
    for agent, ids, step, common in resume_groups(manager.store, latest):
        for begin in range(0, len(ids), manager.group_size):
            chunk = ids[begin : begin + manager.group_size]
            try:
                manager.resume_group(chunk, step if common else None)
                say(f"{_label(item)}: {len(chunk)} {agent} runs go on from step {step:,}")
            except (RunManagerError, CheckpointError) as error:
                say(f"{_label(item)}: cannot resume {len(chunk)} {agent} runs ({error})")
                for key in [k for k, v in run_ids.items() if v in chunk]:
                    del run_ids[key]
    fresh = [spec for spec in item.specs if spec.key not in run_ids]
    for spec, submission in zip(fresh, manager.submit(fresh), strict=True):
        run_ids[spec.key] = submission.run_id
    return [run_ids[spec.key] for spec in item.specs]


def resume_groups(store, latest: dict[str, dict[str, int]]):
    """(agent, run ids, step, whether from a kept checkpoint other than the latest) for each
    group to resume. An agent's runs go on as one group from the latest step they all kept a
    checkpoint of: a campaign killed while a group's members were writing their checkpoints
    leaves them one update apart, and resuming each from its own latest would split the
    group for the rest of its training. Runs with no step in common go on by latest step."""
    for agent, runs in latest.items():
        steps = set(runs.values())
        common = set.intersection(*(set(store.checkpoints(run_id)) for run_id in runs))
        if len(steps) > 1 and common:
            yield agent, list(runs), max(common), True
            continue
        for step in sorted(steps):
            yield agent, [run_id for run_id, s in runs.items() if s == step], step, False


def _label(item: VariantState) -> str:
    return f"{item.experiment.name}/{item.variant.name}"


def export(manager, item: VariantState, run_ids: Sequence[str], out: Path) -> Path:
    from tl_core.shipped import code_version

    path = result_path(out, item.experiment, item.variant)
    shipped = shipped_policies(out) if item.experiment.ship_policies else {}
    runs = []
    for spec, run_id in zip(item.specs, run_ids, strict=True):
        run = manager.get(run_id)
        entry = {
            "agent": spec.agent,
            "seed": spec.seed,
            "run_key": spec.key,
            "metrics": run["metrics"],
            "curve": columns([_point(p) for p in manager.curve(run_id)]),
        }
        resumed = manager.store.resumes(run_id)
        if resumed:  # provenance: new episodes began at these steps
            entry["resumed_at"] = resumed
        if item.experiment.ship_policies and spec.kind == "tabular":
            table = _ship_table(manager, run, spec, path.parent / "tables" / item.variant.name)
            entry["table"] = table.relative_to(out).as_posix()
        elif item.experiment.ship_policies:
            entry["policy"] = shipped.get(spec.key) or (
                _ship_policy(run, spec, path.parent / "policies" / item.variant.name)
                .relative_to(out)
                .as_posix()
            )
        runs.append(entry)
    result = {
        "experiment": item.experiment.name,
        "figure": item.experiment.figure,
        "variant": item.variant.name,
        "preset": item.experiment.preset,
        "overrides": list(item.variant.overrides),
        "budget": item.experiment.budget,
        "command": f"tl campaign run {item.experiment.name}",
        "code_version": code_version(),
        "made": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "config": {
            agent: next(spec.config for spec in item.specs if spec.agent == agent)
            for agent in item.experiment.agents_of(item.variant)
        },
        "runs": runs,
    }
    write_atomically(path, dump(result))
    return path


def measure_variant(item: VariantState, out: Path, workers: int = 1) -> Path:
    """Run the claim's evaluation (`campaign.measures`) on each shipped policy of a written
    variant that has none yet, on `workers` processes, and write the variant again after each
    one (an interrupted measuring loses at most the evaluations under way)."""
    from tl_core.campaign.measures import evaluate_policy_file

    path = result_path(out, item.experiment, item.variant)
    result = load_result(path)
    if result is None:
        raise RuntimeError(f"{path} is missing: nothing to measure")
    pending = [entry for entry in result["runs"] if "evaluation" not in entry]
    tasks = [(item.experiment.measure, str(out / entry["policy"])) for entry in pending]
    if workers <= 1 or len(tasks) <= 1:
        for entry, task in zip(pending, tasks, strict=True):
            entry["evaluation"] = evaluate_policy_file(*task)
            write_atomically(path, dump(result))
        return path
    import multiprocessing

    # spawn: a fresh interpreter per worker, as the run manager's (no forked torch state)
    pool = multiprocessing.get_context("spawn").Pool(min(workers, len(tasks)))
    try:
        for index, evaluation in pool.imap_unordered(_evaluate_indexed, enumerate(tasks)):
            pending[index]["evaluation"] = evaluation
            write_atomically(path, dump(result))
        pool.close()
    finally:
        pool.terminate()  # an error or an interrupt must not wait out 10^6-step episodes
        pool.join()
    return path


def _evaluate_indexed(task: tuple[int, tuple[str, str]]) -> tuple[int, dict[str, Any]]:
    from tl_core.campaign.measures import evaluate_policy_file

    index, (measure, policy) = task
    return index, evaluate_policy_file(measure, policy)


def dump(result: dict[str, Any]) -> str:
    """A variant's JSON, compact: its curves are a third of static/ at the campaign's scale."""
    return json.dumps(result, separators=(",", ":"), allow_nan=False) + "\n"


def columns(points: list[dict[str, Any]]) -> dict[str, list[Any]]:
    """A learning curve as one list per key ({"step": [...], "return": [...], ...})."""
    return {key: [point.get(key) for point in points] for key in CURVE_KEYS}


def points(curve: dict[str, list[Any]] | list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A curve written by `columns` (or as a list of points) as a list of points."""
    if isinstance(curve, list):
        return curve
    keys = list(curve)
    return [dict(zip(keys, values, strict=True)) for values in zip(*curve.values(), strict=True)]


def _point(point: dict[str, Any]) -> dict[str, Any]:
    return {key: _rounded(point.get(key)) for key in CURVE_KEYS}


def _rounded(value: Any) -> Any:
    return round(float(value), 4) if isinstance(value, int | float) else value


def shipped_policies(out: Path) -> dict[str, str]:
    """Run key -> the policy file an experiment under `out` already ships for it, relative
    to `out`. An investigation that measures another experiment's runs in another way (the
    same run keys) reads those files: one file per run in static/, however many read it."""
    shipped = {}
    for path in sorted(out.glob("*/*.json")):
        for entry in (load_result(path) or {}).get("runs", []):
            if "policy" in entry and (out / entry["policy"]).is_file():
                shipped.setdefault(entry["run_key"], str(entry["policy"]))
    return shipped


def _ship_policy(run: dict[str, Any], spec: RunSpec, folder: Path) -> Path:
    """The run's final policy alone (no optimiser state): a small file to play and measure."""
    from tl_core.checkpoints import load_checkpoint, save_checkpoint

    if not run.get("checkpoint"):
        raise RuntimeError(f"run {run['id']} ({spec.agent} seed {spec.seed}) has no checkpoint")
    checkpoint = load_checkpoint(run["checkpoint"])
    name = f"{spec.agent.replace('+', '-')}-seed{spec.seed}.pt"
    return save_checkpoint(
        folder / name,
        config=spec.config,
        agent=spec.agent,
        seed=spec.seed,
        policy=checkpoint["policy"],
        training_state=None,
        metrics=checkpoint["metrics"],
    )


def _ship_table(manager, run: dict[str, Any], spec: RunSpec, folder: Path) -> Path:
    """A tabular run's final Q table, as `.npy` (a few kB)."""
    import numpy as np

    _, arrays = manager.latest_snapshot(run["id"])
    if not arrays or "q" not in arrays:
        raise RuntimeError(f"run {run['id']} ({spec.agent} seed {spec.seed}) has no Q table")
    path = folder / f"{spec.agent.replace('+', '-')}-seed{spec.seed}.npy"
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp.npy")
    np.save(temporary, np.asarray(arrays["q"], dtype=np.float64))
    os.replace(temporary, path)
    return path


def write_atomically(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def shares_runs_of(item: VariantState, others: Sequence[VariantState]) -> str | None:
    """The other variant whose runs are all of this one's (the same run keys), if any: an
    investigation that measures a paper experiment's runs again trains none of its own."""
    keys = {spec.key for spec in item.specs}
    for other in others:
        if _label(other) != _label(item) and keys <= {spec.key for spec in other.specs}:
            return _label(other)
    return None


def estimate(
    items: Sequence[VariantState],
    out: Path,
    workers: int,
    measured_from: Sequence[VariantState] = (),
    done_steps: dict[str, int] | None = None,
) -> dict[str, Any]:
    """Steps left (in Hopper steps, Ant and Humanoid weighted) and hours at the rate the
    campaign has measured so far (or `DEFAULT_WORKER_RATE` per worker). `done_steps`: steps
    the unwritten variants have already done, by label (packed progress)."""
    done_steps = done_steps or {}
    left = 0.0
    # a run that two variants share (same run key) trains once, and not at all when written
    counted = {
        spec.key
        for item in (*items, *measured_from)
        if item.state in ("done", "unmeasured")
        for spec in item.specs
    }
    for item in items:
        if item.state not in ("missing", "stale"):
            continue
        own = sum(int(s.config["steps"]) for s in item.specs if s.key not in counted)
        counted.update(s.key for s in item.specs)
        env_id = item.specs[0].config.get("env_id", "") if item.specs else ""
        left += max(0, own - done_steps.get(_label(item), 0)) * step_cost(env_id)
    rate = measured_rate([*items, *measured_from], out) or DEFAULT_WORKER_RATE
    per_second = rate * max(1, workers)
    return {
        "steps_left": int(left),
        "steps_per_second": per_second,
        "hours": left / per_second / 3600,
    }


def measured_rate(items: Sequence[VariantState], out: Path) -> float | None:
    """Steps a second of one worker, over the written variants' runs (a group's members share
    a worker: its rate is a member's times the group size)."""
    steps = seconds = 0.0
    for item in items:
        if item.state not in ("done", "unmeasured") or item.specs[0].kind != "ppo":
            continue
        result = load_result(result_path(out, item.experiment, item.variant)) or {"runs": []}
        for entry in result["runs"]:
            metrics = entry["metrics"]
            group = max(1, int(metrics.get("group_size", 1)))
            if metrics.get("seconds"):
                steps += metrics["steps"]
                seconds += metrics["seconds"] / group
    return steps / seconds if seconds else None

"""Shipped results: small checkpoints and learning curves in `static/`, each made by the
project's own commands, so the dashboard and `tl reproduce` start from them instantly.

`static/MANIFEST.json` lists every artifact with the command that made it (the `tl train`
line of its run), its seed and steps, the code version, and the metric measured on it by a
stated evaluation protocol. `tl static verify` reloads each checkpoint and re-measures its
metric within the stated tolerance (`--quick`: a short episode against the manifest's quick
value, what the test suite runs). `tl static build` trains (or reuses, through the run store)
and exports them. `import_into(store)` turns each checkpoint into a finished run of the store
with the same key as the run it came from, so asking for that run reuses it.
"""

from __future__ import annotations

import json
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tl_core
from tl_core.paths import data_folder
from tl_core.runs.spec import ALGORITHM_VERSIONS, RunSpec, key_config, specs_for
from tl_core.time_limits import Switches

STATIC_DIR = data_folder("tl_core", "static")  # the checkout's static/, or the installed copy
MANIFEST_NAME = "MANIFEST.json"
EVAL_SEED = 12345  # evaluation episodes of the manifest's measurements use seeds from here
MAX_BYTES = 30 * 1024 * 1024


@dataclass(frozen=True)
class Artifact:
    """One shipped checkpoint: the run it comes from, and how its metric is measured."""

    name: str
    purpose: str
    preset: str
    agent: str
    metric: str  # a key of tl_core.evaluation.evaluate's result, or "agreement"
    episodes: int
    time_limit: int | None = None  # None: the preset's final evaluation limit
    tolerance: float = 0.02  # relative, on re-measuring
    quick_time_limit: int = 300
    seed: int = 0
    overrides: tuple[str, ...] = ()


ARTIFACTS = (
    Artifact(
        "photo-finish-ta",
        "Hopper T=300, time-aware: the photo finish (Fig. 5)",
        "hopper-photo-finish",
        "ta",
        "final_x",
        episodes=10,
    ),
    Artifact(
        "photo-finish-standard",
        "Hopper T=300, standard (Fig. 5)",
        "hopper-photo-finish",
        "standard",
        "final_x",
        episodes=10,
    ),
    Artifact(
        "peb-hopper-peb",
        "Hopper trained on 200-step episodes, PEB (Fig. 6)",
        "hopper-peb",
        "peb",
        "length",
        episodes=1,
        quick_time_limit=2000,
    ),
    Artifact(
        "peb-hopper-standard",
        "Hopper trained on 200-step episodes, standard (Fig. 6)",
        "hopper-peb",
        "standard",
        "length",
        episodes=1,
        quick_time_limit=2000,
    ),
    Artifact(
        "walker-peb-peb",
        "Walker2d trained on 300-step episodes, PEB (Fig. 6)",
        "walker-peb",
        "peb",
        "length",
        episodes=1,
        quick_time_limit=2000,
    ),
    Artifact(
        "walker-peb-standard",
        "Walker2d trained on 300-step episodes, standard (Fig. 6)",
        "walker-peb",
        "standard",
        "length",
        episodes=1,
        quick_time_limit=2000,
    ),
    Artifact(
        "inverted-pendulum-ta",
        "InvertedPendulum, time-aware (Fig. 4)",
        "inverted-pendulum-values",
        "ta",
        "return",
        episodes=5,
    ),
    Artifact(
        "inverted-pendulum-standard",
        "InvertedPendulum, standard (Fig. 4)",
        "inverted-pendulum-values",
        "standard",
        "return",
        episodes=5,
    ),
    Artifact(
        "queue-of-cars-ta",
        "Queue of Cars PPO, time-aware (Fig. 2)",
        "queue-of-cars-ppo",
        "ta",
        "agreement",
        episodes=1,
        quick_time_limit=15,
    ),
    Artifact(
        "queue-of-cars-standard",
        "Queue of Cars PPO, standard (Fig. 2)",
        "queue-of-cars-ppo",
        "standard",
        "agreement",
        episodes=1,
        quick_time_limit=15,
    ),
    Artifact(
        "cube-pusher-peb",
        "Infinite Cube Pusher, PEB: targets per 1000 steps (Fig. 6)",
        "cube-pusher-peb",
        "peb",
        "targets",
        episodes=5,
        tolerance=0.1,
        quick_time_limit=200,
    ),
    Artifact(
        "cube-pusher-standard",
        "Infinite Cube Pusher, standard (Fig. 6)",
        "cube-pusher-peb",
        "standard",
        "targets",
        episodes=5,
        tolerance=0.1,
        quick_time_limit=200,
    ),
)


@dataclass(frozen=True)
class CurveSet:
    """Learning curves of several runs (no checkpoints): Fig. 3's comparison."""

    name: str
    purpose: str
    preset: str
    agents: tuple[str, ...]
    seeds: tuple[int, ...] = (0,)
    overrides: tuple[str, ...] = ()


CURVE_SETS = (
    CurveSet(
        "mujoco-ta-hopper-gamma0.99",
        "Fig. 3a on Hopper: TA-PPO and PPO, gamma=0.99",
        "hopper",
        ("ta", "standard"),
    ),
    CurveSet(
        "mujoco-ta-hopper-gamma1",
        "Fig. 3b on Hopper: TA-PPO and PPO, gamma=1",
        "hopper",
        ("ta", "standard"),
        overrides=("gamma=1",),
    ),
)


class StaticError(RuntimeError):
    pass


def artifact_spec(artifact: Artifact) -> RunSpec:
    from tl_core.presets import get_preset, resolve

    preset = get_preset(artifact.preset)
    config, _ = resolve(preset, list(artifact.overrides))
    [spec] = specs_for(
        preset.name, preset.kind, config, Switches.parse(artifact.agent), [artifact.seed]
    )
    return spec


def command_of(preset: str, agent: str, seeds: Sequence[int], overrides: Sequence[str]) -> str:
    parts = ["tl", "train", preset, "--agent", agent, "--seed-list", ",".join(map(str, seeds))]
    for override in overrides:
        parts += ["--set", override]
    return " ".join(parts)


def code_version() -> dict[str, str]:
    version = {"package": tl_core.__version__, **ALGORITHM_VERSIONS}
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=STATIC_DIR.parent,
            timeout=5,
        )
        if commit.returncode == 0:
            version["commit"] = commit.stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        pass
    return version


# -- measuring --------------------------------------------------------------------------------


def measure(artifact: Artifact, policy, config: dict[str, Any], quick: bool = False) -> float:
    """The artifact's metric by its protocol (deterministic: fixed evaluation seeds)."""
    if artifact.metric == "agreement":
        return queue_of_cars_agreement(policy, config)
    from tl_core.evaluation import evaluate

    limit = (
        artifact.quick_time_limit
        if quick
        else (artifact.time_limit or config.get("eval_time_limit") or config["time_limit"])
    )
    episodes = 1 if quick else artifact.episodes
    result = evaluate(
        policy,
        config["env_id"],
        int(limit),
        bool(config["time_aware"]),
        episodes,
        EVAL_SEED,
        float(config["gamma"]),
        config.get("env_kwargs"),
    )
    return float(result[artifact.metric])


def queue_of_cars_agreement(policy, config: dict[str, Any]) -> float:
    """`tl_core.analysis.queue_of_cars.agreement` of a PPO policy trained with `config`."""
    from tl_core.analysis import queue_of_cars

    limit, gamma = int(config["time_limit"]), float(config["gamma"])
    p = queue_of_cars.policy_p_dangerous(policy, limit, bool(config["time_aware"]))
    return queue_of_cars.agreement(p, limit, gamma)


# -- the manifest -----------------------------------------------------------------------------


def load_manifest(directory: Path = STATIC_DIR) -> dict[str, Any]:
    path = directory / MANIFEST_NAME
    if not path.is_file():
        return {"artifacts": []}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise StaticError(f"{path} is not valid JSON: {error}") from None


def verify(
    directory: Path = STATIC_DIR, quick: bool = False, names: Sequence[str] = ()
) -> list[dict[str, Any]]:
    """Reload every checkpoint and re-measure its metric; one result per artifact."""
    from tl_core.checkpoints import CheckpointError, load_checkpoint

    by_name = {a.name: a for a in ARTIFACTS}
    results = []
    for entry in load_manifest(directory)["artifacts"]:
        if entry["kind"] != "checkpoint" or (names and entry["name"] not in names):
            continue
        artifact = by_name.get(entry["name"])
        expected = entry["quick_metric" if quick else "metric"]
        result = {
            "name": entry["name"],
            "metric": expected["name"],
            "expected": expected["value"],
            "tolerance": expected["tolerance"],
        }
        try:
            checkpoint = load_checkpoint(directory / entry["path"])
            if artifact is None:
                raise StaticError(f"{entry['name']} is not a known artifact")
            measured = measure(artifact, checkpoint["policy"], checkpoint["config"], quick)
        except (CheckpointError, StaticError) as error:
            results.append({**result, "measured": None, "ok": False, "error": str(error)})
            continue
        scale = max(abs(expected["value"]), 1.0)
        ok = abs(measured - expected["value"]) <= expected["tolerance"] * scale
        results.append({**result, "measured": measured, "ok": bool(ok)})
    return results


# -- building ---------------------------------------------------------------------------------


def build(
    manager, directory: Path = STATIC_DIR, names: Sequence[str] = (), progress=print
) -> dict[str, Any]:
    """Train (or reuse) every artifact's run through `manager`, export it, measure it."""
    from tl_core.checkpoints import load_checkpoint, save_checkpoint

    chosen = [a for a in ARTIFACTS if not names or a.name in names]
    curve_sets = [c for c in CURVE_SETS if not names or c.name in names]
    specs = [artifact_spec(a) for a in chosen]
    curve_specs = {c.name: _curve_specs(c) for c in curve_sets}
    submissions = manager.submit(specs + [s for group in curve_specs.values() for s in group])
    run_ids = [s.run_id for s in submissions]
    statuses = manager.wait(run_ids)
    failed = [r for r, s in statuses.items() if s != "done"]
    if failed:
        raise StaticError(f"runs did not finish: {', '.join(failed)}")
    manifest = load_manifest(directory)
    entries = {e["name"]: e for e in manifest["artifacts"]}
    (directory / "checkpoints").mkdir(parents=True, exist_ok=True)
    (directory / "curves").mkdir(parents=True, exist_ok=True)
    for artifact, spec, submission in zip(chosen, specs, submissions, strict=False):
        run = manager.get(submission.run_id)
        checkpoint = load_checkpoint(run["checkpoint"])
        path = Path("checkpoints") / f"{artifact.name}.pt"
        save_checkpoint(
            directory / path,
            config=checkpoint["config"],
            agent=artifact.agent,
            seed=artifact.seed,
            policy=checkpoint["policy"],
            training_state=None,
            metrics=run["metrics"],
        )
        curve_path = Path("curves") / f"{artifact.name}.json"
        (directory / curve_path).write_text(json.dumps(manager.curve(submission.run_id)))
        value = measure(artifact, checkpoint["policy"], checkpoint["config"])
        quick = measure(artifact, checkpoint["policy"], checkpoint["config"], quick=True)
        progress(f"{artifact.name}: {artifact.metric} = {value:.4g} (quick {quick:.4g})")
        entries[artifact.name] = {
            "name": artifact.name,
            "kind": "checkpoint",
            "purpose": artifact.purpose,
            "path": str(path),
            "curve": str(curve_path),
            "command": command_of(
                artifact.preset, artifact.agent, [artifact.seed], artifact.overrides
            ),
            "preset": artifact.preset,
            "agent": artifact.agent,
            "seed": artifact.seed,
            "steps": run["metrics"]["steps"],
            "run_key": spec.key,
            "code_version": code_version(),
            "training_metrics": {
                k: run["metrics"][k] for k in ("return", "score", "length") if k in run["metrics"]
            },
            "metric": {
                "name": artifact.metric,
                "value": value,
                "episodes": artifact.episodes,
                "time_limit": artifact.time_limit
                or checkpoint["config"].get("eval_time_limit")
                or checkpoint["config"]["time_limit"],
                "eval_seed": EVAL_SEED,
                "tolerance": artifact.tolerance,
            },
            "quick_metric": {
                "name": artifact.metric,
                "value": quick,
                "episodes": 1,
                "time_limit": artifact.quick_time_limit,
                "eval_seed": EVAL_SEED,
                "tolerance": artifact.tolerance,
            },
            "bytes": (directory / path).stat().st_size,
        }
    offset = len(chosen)
    for curve_set in curve_sets:
        group = curve_specs[curve_set.name]
        ids = run_ids[offset : offset + len(group)]
        offset += len(group)
        path = Path("curves") / f"{curve_set.name}.json"
        runs = [
            {
                "agent": spec.agent,
                "seed": spec.seed,
                "run_key": spec.key,
                "metrics": manager.get(run_id)["metrics"],
                "curve": manager.curve(run_id),
            }
            for spec, run_id in zip(group, ids, strict=True)
        ]
        (directory / path).write_text(json.dumps({"name": curve_set.name, "runs": runs}))
        entries[curve_set.name] = {
            "name": curve_set.name,
            "kind": "curves",
            "purpose": curve_set.purpose,
            "path": str(path),
            "preset": curve_set.preset,
            "commands": [
                command_of(curve_set.preset, agent, curve_set.seeds, curve_set.overrides)
                for agent in curve_set.agents
            ],
            "seeds": list(curve_set.seeds),
            "code_version": code_version(),
            "bytes": (directory / path).stat().st_size,
        }
    manifest = {
        "about": "Made by `tl static build`; checked by `tl static verify`.",
        "artifacts": sorted(entries.values(), key=lambda e: e["name"]),
    }
    total = sum(e["bytes"] for e in manifest["artifacts"])
    if total > MAX_BYTES:
        raise StaticError(f"static/ would hold {total} bytes, over {MAX_BYTES}")
    _write_atomically(directory / MANIFEST_NAME, json.dumps(manifest, indent=2) + "\n")
    return manifest


def _curve_specs(curve_set: CurveSet) -> list[RunSpec]:
    from tl_core.presets import get_preset, resolve

    preset = get_preset(curve_set.preset)
    config, _ = resolve(preset, list(curve_set.overrides))
    return [
        spec
        for agent in curve_set.agents
        for spec in specs_for(
            preset.name, preset.kind, config, Switches.parse(agent), curve_set.seeds
        )
    ]


def _write_atomically(path: Path, text: str) -> None:
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False) as handle:
        handle.write(text)
    Path(handle.name).chmod(0o644)  # a shipped file, readable by all (mkstemp makes it 0600)
    Path(handle.name).replace(path)


# -- into a run store -------------------------------------------------------------------------


def import_into(
    store, directory: Path = STATIC_DIR, should_stop: Callable[[], bool] = lambda: False
) -> list[str]:
    """Make each shipped checkpoint a finished run of `store` (its key is the run's own), so
    asking for that run reuses it at once. Skips what the store already has, and artifacts
    made with settings the presets no longer have. Returns the names imported; stops before
    the next artifact once `should_stop()`."""
    from tl_core.checkpoints import load_checkpoint

    by_name = {a.name: a for a in ARTIFACTS}
    imported = []
    for entry in load_manifest(directory)["artifacts"]:
        if should_stop():
            break
        artifact = by_name.get(entry["name"])
        if entry["kind"] != "checkpoint" or artifact is None:
            continue
        spec = artifact_spec(artifact)
        if spec.key != entry["run_key"] or store.find_reusable(spec.key) is not None:
            continue
        checkpoint = load_checkpoint(directory / entry["path"])
        if key_config(checkpoint["config"]) != key_config(spec.config):
            continue
        curve = json.loads((directory / entry["curve"]).read_text())
        with store.atomically():  # a process killed here leaves no half-imported run
            run_id = store.create_run(spec, "static", spec.config.get("steps"))
            for point in curve:
                store.add_curve_point(run_id, point["step"], point)
            store.add_snapshot(run_id, entry["steps"], checkpoint["policy"].arrays())
            store.add_checkpoint(run_id, entry["steps"], str(directory / entry["path"]), keep=1)
            store.finish(run_id, "done", metrics=checkpoint["metrics"])
        imported.append(artifact.name)
    return imported


__all__ = ["ARTIFACTS", "CURVE_SETS", "StaticError", "build", "import_into", "verify"]

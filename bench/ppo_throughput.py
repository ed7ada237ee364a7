"""Benchmark: PPO throughput on Hopper-v5, from the bare physics up to seed groups, in one run.

Every measurement runs in its own spawned process (so each peak RSS, `ru_maxrss`, is its own)
with one torch thread (`torch.set_num_threads(1)`, OMP_NUM_THREADS=1), kept to one core as
the local executor keeps its workers (`tl_core.runs.executors.pin_to_core`; the two processes
of (e) to two cores). Rates are environment
steps per second, in total over a group's members. Rows:

- (a) physics only: `mujoco.mj_step(model, data, 4)` on Gymnasium's `hopper.xml`, random
  actions written to `data.ctrl`, then the v5 observation (qpos[1:], clip(qvel, -10, 10)).
  It resets the way Gymnasium does (qpos0 and zero velocity plus U(-5e-3, 5e-3) noise, then
  `mj_forward`) when Hopper is unhealthy (z <= 0.7, |angle| >= 0.2 or a state entry outside
  (-100, 100)) or after 1000 steps. It leaves out what Gymnasium adds per step: the
  `mj_rnePostConstraint` call, the reward, the info dict and the wrappers.
- (b) `gym.make("Hopper-v5")` with random actions, resetting when an episode ends.
- (b2) `tl_core.envs.vector.GroupEnvs` with random actions, G members of one env each (the
  layout of a seed group), backend "auto" (the row says which backend stepped it).
- (c) our PPO, `PPO(PPOConfig("Hopper-v5", time_limit=1000, peb=True), seeds)` for each
  group size G (seeds 0, 1000, ...), the paper's hyperparameters; rollout and update timed
  apart. PEB bootstraps at truncations, as SB3 does, so both compute the same targets.
- (d) Stable-Baselines3's PPO, identical hyperparameters: n_steps 2048, batch 64, 10 epochs,
  lr 3e-4, gamma 0.99, GAE 0.95, clip 0.2, no entropy bonus, vf 0.5, max_grad_norm 0.5,
  separate 64-64 tanh policy and value networks, orthogonal init,
  `VecNormalize(norm_obs=True, norm_reward=False, clip_obs=10)`, device cpu. SB3's
  `ActorCriticPolicy` gives Adam eps 1e-5 when no optimizer_kwargs are passed (not torch's
  1e-8), the same as ours; the row reports the eps its optimizer really has.
- (e) two processes of our PPO at the largest group size at once, started together (a
  barrier): their steps over the wall time from the first start to the last end, and the
  ratio to one process alone (c).

Targets, printed beside the ratios (a benchmark prints, it never fails): the largest group
>= 0.6x (a); >= 8x SB3; its peak RSS <= 2x SB3's; two processes >= 1.7x one. G=1 is printed
on its own, compared with nothing. `--repeats R` gives the median of R rounds (each round runs
every row once, in the order above). The random-action rows run `--random-steps` env steps.

    python bench/ppo_throughput.py [--steps 20480] [--repeats 1] [--group-sizes 1,10]
        [--random-steps 40960] [--skip-sb3] [--json]

Needs the bench extra (stable-baselines3): pip install -c constraints.txt -e ".[bench]"
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import queue
import resource
import statistics
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

# before numpy or torch load, here and (inherited) in every spawned child
os.environ["OMP_NUM_THREADS"] = "1"

ENV_ID = "Hopper-v5"
TIME_LIMIT = 1000
FRAME_SKIP = 4  # Hopper-v5's
RESET_NOISE = 5e-3  # Hopper-v5's reset_noise_scale
SEED_STRIDE = 1000  # member m of a group has seed `seed + 1000 * m`
BARRIER_TIMEOUT_S = 600.0
SB3_MISSING = 'stable-baselines3 is not installed: pip install -c constraints.txt -e ".[bench]"'

Result = dict[str, Any]
Task = Callable[..., Result]


# -- the measurements (each runs in a child process) ---------------------------------------------


def physics_loop(steps: int, seed: int) -> Result:
    """(a) `mj_step` with random controls and the v5 observation, resetting like Gymnasium."""
    import gymnasium.envs.mujoco
    import mujoco
    import numpy as np

    xml = os.path.join(os.path.dirname(gymnasium.envs.mujoco.__file__), "assets", "hopper.xml")
    model = mujoco.MjModel.from_xml_path(xml)
    data = mujoco.MjData(model)
    init_qpos, init_qvel = data.qpos.copy(), data.qvel.copy()
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, model.nu))

    def reset() -> np.ndarray:
        data.qpos[:] = init_qpos + rng.uniform(-RESET_NOISE, RESET_NOISE, model.nq)
        data.qvel[:] = init_qvel + rng.uniform(-RESET_NOISE, RESET_NOISE, model.nv)
        mujoco.mj_forward(model, data)
        return hopper_observation(data.qpos, data.qvel)

    reset()
    elapsed = 0
    started = time.perf_counter()
    for action in actions:
        data.ctrl[:] = action
        mujoco.mj_step(model, data, FRAME_SKIP)
        hopper_observation(data.qpos, data.qvel)
        elapsed += 1
        if elapsed >= TIME_LIMIT or not hopper_healthy(data.qpos, data.qvel):
            reset()
            elapsed = 0
    return rate(steps, time.perf_counter() - started)


def hopper_observation(qpos: Any, qvel: Any) -> Any:
    import numpy as np

    return np.concatenate((qpos[1:], np.clip(qvel, -10.0, 10.0)))


def hopper_healthy(qpos: Any, qvel: Any) -> bool:
    """Hopper-v5's `is_healthy` with its default ranges."""
    import numpy as np

    z, angle = qpos[1], qpos[2]
    state = np.concatenate((qpos[2:], qvel))  # state_vector()[2:]
    return bool(np.all(np.abs(state) < 100.0)) and z > 0.7 and -0.2 < angle < 0.2


def gymnasium_loop(steps: int, seed: int) -> Result:
    """(b) `gym.make("Hopper-v5")` with random actions."""
    import gymnasium as gym
    import numpy as np

    env = gym.make(ENV_ID)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, 3)).astype(np.float32)
    started = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    seconds = time.perf_counter() - started
    env.close()
    return rate(steps, seconds)


def group_envs_loop(steps: int, seed: int, members: int) -> Result:
    """(b2) `GroupEnvs` of `members` members of one env each, random actions."""
    import numpy as np

    from tl_core.envs.vector import GroupEnvs

    envs = GroupEnvs(ENV_ID, group_seeds(seed, members), 1, TIME_LIMIT, False)
    envs.reset()
    calls = max(1, steps // members)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (calls, members, 3))
    started = time.perf_counter()
    for action in actions:
        envs.step(action)
    seconds = time.perf_counter() - started
    envs.close()
    return {**rate(calls * members, seconds), "backend": envs.backend}


def ours_ppo(steps: int, seed: int, members: int, barrier: Any = None) -> Result:
    """(c) our PPO on a seed group, `steps` env steps per member; (e) passes a barrier."""
    import torch

    torch.set_num_threads(1)
    from tl_core.agents.ppo import PPO, PPOConfig

    agent = PPO(
        PPOConfig(env_id=ENV_ID, time_limit=TIME_LIMIT, peb=True), group_seeds(seed, members)
    )
    if barrier is not None:
        barrier.wait(BARRIER_TIMEOUT_S)
    rollout_seconds = update_seconds = 0.0
    start = time.monotonic()  # system-wide: (e) compares the two processes' clocks
    while agent.steps < steps:
        a = time.perf_counter()
        rollout = agent.collect_rollout()
        b = time.perf_counter()
        agent.update(rollout)
        rollout_seconds += b - a
        update_seconds += time.perf_counter() - b
    end = time.monotonic()
    agent.close()
    return {
        **rate(agent.steps * members, end - start),
        "rollout_seconds": rollout_seconds,
        "update_seconds": update_seconds,
        "backend": agent.envs.backend,
        "return_last_20": mean_or_none([r for r, _ in agent.finished_episodes[0][-20:]]),
        "start": start,
        "end": end,
    }


def sb3_ppo(steps: int, seed: int) -> Result:
    """(d) Stable-Baselines3's PPO with our hyperparameters, one env."""
    import torch

    torch.set_num_threads(1)
    try:
        from stable_baselines3 import PPO
    except ImportError:
        return {"error": SB3_MISSING}
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    envs = VecNormalize(
        make_vec_env(ENV_ID, n_envs=1, seed=seed),  # Monitor-wrapped: info["episode"]
        norm_obs=True,
        norm_reward=False,
        clip_obs=10.0,
    )
    model = PPO("MlpPolicy", envs, seed=seed, device="cpu", verbose=0, **sb3_hyperparameters())
    callback = sb3_timer()
    started = time.perf_counter()
    model.learn(steps, callback=callback)
    seconds = time.perf_counter() - started
    envs.close()
    return {
        **rate(model.num_timesteps, seconds),
        "rollout_seconds": callback.rollout_seconds,
        "update_seconds": seconds - callback.rollout_seconds,
        "return_last_20": mean_or_none(callback.returns[-20:]),
        "adam_eps": float(model.policy.optimizer.param_groups[0]["eps"]),
    }


def sb3_hyperparameters() -> dict[str, Any]:
    import torch

    return {
        "n_steps": 2048,
        "batch_size": 64,
        "n_epochs": 10,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "vf_coef": 0.5,
        "max_grad_norm": 0.5,
        "policy_kwargs": {
            "net_arch": {"pi": [64, 64], "vf": [64, 64]},
            "activation_fn": torch.nn.Tanh,
            "ortho_init": True,
        },
    }


def sb3_timer() -> Any:
    """An SB3 callback that times the rollouts and keeps the finished episodes' returns."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Timer(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.returns: list[float] = []
            self.rollout_seconds = 0.0
            self._rollout_start = 0.0

        def _on_rollout_start(self) -> None:
            self._rollout_start = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.rollout_seconds += time.perf_counter() - self._rollout_start

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.returns.append(float(info["episode"]["r"]))
            return True

    return Timer()


def rate(steps: int, seconds: float) -> Result:
    return {"steps": steps, "seconds": seconds, "steps_per_second": steps / seconds}


def group_seeds(seed: int, members: int) -> list[int]:
    return [seed + SEED_STRIDE * m for m in range(members)]


def mean_or_none(values: Sequence[float]) -> float | None:
    return float(statistics.fmean(values)) if values else None


# -- processes ------------------------------------------------------------------------------------


def _child(index: int, task: Task, kwargs: dict[str, Any], out: Any) -> None:
    from tl_core.runs.executors import pin_to_core

    pin_to_core(index)  # on its own core, as the local executor's workers run
    try:
        result = task(**kwargs)
    except Exception:
        result = {"error": traceback.format_exc(limit=4)}
    result["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out.put((index, result))


def in_processes(jobs: Sequence[tuple[Task, dict[str, Any]]], together: bool = False) -> list:
    """Run each (task, kwargs) in its own spawned process, all at once; their results in order.
    `together`: the tasks get one barrier to start their timed part at the same moment."""
    context = multiprocessing.get_context("spawn")
    out = context.Queue()
    barrier = context.Barrier(len(jobs)) if together else None
    processes = []
    for index, (task, kwargs) in enumerate(jobs):
        extra = {"barrier": barrier} if together else {}
        process = context.Process(target=_child, args=(index, task, {**kwargs, **extra}, out))
        process.start()
        processes.append(process)
    results = collect(processes, out)
    for process in processes:
        process.join()
    return [results[i] for i in range(len(jobs))]


def collect(processes: Sequence[Any], out: Any) -> dict[int, Result]:
    """Every process's result; one that died without answering gets an error."""
    results: dict[int, Result] = {}
    while len(results) < len(processes):
        try:
            index, result = out.get(timeout=2.0)
            results[index] = result
        except queue.Empty:
            for index, process in enumerate(processes):
                if index not in results and process.exitcode not in (None, 0):
                    results[index] = {"error": f"the process died (exit code {process.exitcode})"}
    return results


def in_process(task: Task, **kwargs: Any) -> Result:
    return in_processes([(task, kwargs)])[0]


def pair_result(runs: Sequence[Result]) -> Result:
    """(e): both processes' steps over the wall time from the first start to the last end."""
    errors = [run["error"] for run in runs if "error" in run]
    if errors:
        return {"error": errors[0]}
    seconds = max(run["end"] for run in runs) - min(run["start"] for run in runs)
    steps = sum(run["steps"] for run in runs)
    return {
        **rate(steps, seconds),
        "sum_of_rates": sum(run["steps_per_second"] for run in runs),
        "peak_rss_mib": max(run["peak_rss_mib"] for run in runs),
        "backend": runs[0]["backend"],
    }


# -- the run --------------------------------------------------------------------------------------


def plan(args: argparse.Namespace) -> list[tuple[str, str, Callable[[], Result]]]:
    """(key, label, measure) of every row, in the order a round runs them."""
    seed, steps, random_steps = args.seed, args.steps, args.random_steps
    rows: list[tuple[str, str, Callable[[], Result]]] = [
        (
            "a",
            "(a)  physics only (mj_step)",
            lambda: in_process(physics_loop, steps=random_steps, seed=seed),
        ),
        (
            "b",
            "(b)  gym.make(Hopper-v5)",
            lambda: in_process(gymnasium_loop, steps=random_steps, seed=seed),
        ),
    ]
    for g in args.group_sizes:
        rows.append(
            (
                f"b2_g{g}",
                f"(b2) GroupEnvs, {g} env{'s' * (g > 1)}",
                lambda g=g: in_process(group_envs_loop, steps=random_steps, seed=seed, members=g),
            )
        )
    for g in args.group_sizes:
        rows.append(
            (
                f"c_g{g}",
                f"(c)  ours PPO, G={g}",
                lambda g=g: in_process(ours_ppo, steps=steps, seed=seed, members=g),
            )
        )
    if not args.skip_sb3:
        rows.append(("d", "(d)  SB3 PPO", lambda: in_process(sb3_ppo, steps=steps, seed=seed)))
    big = max(args.group_sizes)
    job = (ours_ppo, {"steps": steps, "seed": seed, "members": big})
    rows.append(
        (
            "e",
            f"(e)  2 processes x ours G={big}",
            lambda: pair_result(in_processes([job, job], together=True)),
        )
    )
    return rows


def median_result(runs: Sequence[Result]) -> Result:
    """The median of every number over the runs that worked (the first run's other values)."""
    good = [run for run in runs if "error" not in run]
    if not good:
        return {"error": runs[0]["error"], "runs": list(runs)}
    summary: Result = {}
    for key, value in good[0].items():
        numbers = [run[key] for run in good if isinstance(run.get(key), int | float)]
        is_number = isinstance(value, int | float) and not isinstance(value, bool)
        summary[key] = statistics.median(numbers) if is_number and numbers else value
    summary["runs"] = list(runs)
    return summary


def ratio(numerator: Result | None, denominator: Result | None, key: str) -> float | None:
    if not numerator or not denominator:
        return None
    top, bottom = numerator.get(key), denominator.get(key)
    if top is None or not bottom:
        return None
    return top / bottom


def target_ratios(rows: dict[str, Result], big: int) -> list[Result]:
    """The ratios with targets: name, value, comparison, target, met."""
    ours, sb3 = rows.get(f"c_g{big}"), rows.get("d")
    checks = [
        (f"ours G={big} / physics (a)", ratio(ours, rows.get("a"), "steps_per_second"), ">=", 0.6),
        (f"ours G={big} / SB3 (d)", ratio(ours, sb3, "steps_per_second"), ">=", 8.0),
        (f"peak RSS, ours G={big} / SB3", ratio(ours, sb3, "peak_rss_mib"), "<=", 2.0),
        (
            f"2 processes (e) / 1 process (c, G={big})",
            ratio(rows.get("e"), ours, "steps_per_second"),
            ">=",
            1.7,
        ),
    ]
    return [
        {
            "name": name,
            "value": value,
            "comparison": comparison,
            "target": target,
            "met": None
            if value is None
            else (value >= target if comparison == ">=" else value <= target),
        }
        for name, value, comparison, target in checks
    ]


def row_line(key: str, label: str, result: Result, physics: Result | None) -> str:
    if "error" in result:
        return f"{label:34s} failed: {result['error'].strip().splitlines()[-1]}"
    vs = ratio(result, physics, "steps_per_second") if key != "c_g1" else None
    parts = [
        f"{label:34s}",
        f"{result['steps_per_second']:9.0f}",
        f"{result['peak_rss_mib']:7.0f} MiB",
        f"{vs:7.2f}x" if vs is not None else f"{'':>8s}",
    ]
    notes = []
    if "backend" in result:
        notes.append(result["backend"])
    if "rollout_seconds" in result:
        notes.append(
            f"rollout {result['rollout_seconds']:.1f} s, update {result['update_seconds']:.1f} s"
        )
    if "adam_eps" in result:
        notes.append(f"Adam eps {result['adam_eps']:g}")
    if "sum_of_rates" in result:
        notes.append(f"sum of the two rates {result['sum_of_rates']:.0f}")
    return "  ".join(parts) + ("  " + "; ".join(notes) if notes else "")


def print_report(
    args: argparse.Namespace, labels: dict[str, str], rows: dict[str, Result], targets: list[Result]
) -> None:
    print(
        f"{ENV_ID}, paper hyperparameters, {args.steps} env steps per member (PPO), "
        f"{args.random_steps} (random actions), median of {args.repeats}, one torch thread each"
    )
    print(f"{'':34s}  {'steps/s':>9s}  {'peak RSS':>11s}  {'vs (a)':>8s}")
    for key, label in labels.items():
        print(row_line(key, label, rows[key], rows.get("a")))
    print("targets")
    for check in targets:
        value = "n/a" if check["value"] is None else f"{check['value']:.2f}x"
        met = {True: "met", False: "MISSED", None: ""}[check["met"]]
        target = f"(target {check['comparison']} {check['target']:g}x)"
        print(f"  {check['name']:40s} {value:>8s}  {target} {met}")
    returns = {k: rows[k].get("return_last_20") for k in rows if "return_last_20" in rows[k]}
    if returns:
        shown = ", ".join(f"{k} {v:.0f}" if v is not None else f"{k} -" for k, v in returns.items())
        print(f"return of member 0's last 20 training episodes: {shown}")


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20480, help="env steps per member (PPO)")
    parser.add_argument("--repeats", type=int, default=1, help="median of this many rounds")
    parser.add_argument("--group-sizes", default="1,10", help="comma-separated, e.g. 1,10")
    parser.add_argument("--random-steps", type=int, default=40960, help="random-action rows")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-sb3", action="store_true")
    parser.add_argument("--json", action="store_true", help="one JSON object with every number")
    args = parser.parse_args()
    args.group_sizes = sorted({int(g) for g in args.group_sizes.split(",") if g.strip()})
    if not args.group_sizes or min(args.group_sizes) < 1:
        parser.error("--group-sizes needs positive integers")
    if args.steps < 1 or args.repeats < 1 or args.random_steps < 1:
        parser.error("--steps, --repeats and --random-steps must be positive")
    return args


def main() -> None:
    args = parse_args()
    rows = plan(args)
    runs: dict[str, list[Result]] = {key: [] for key, _, _ in rows}
    for _ in range(args.repeats):
        for key, _, measure in rows:
            runs[key].append(measure())
    summary = {key: median_result(results) for key, results in runs.items()}
    targets = target_ratios(summary, max(args.group_sizes))
    labels = {key: label for key, label, _ in rows}
    if args.json:
        settings = {k: v for k, v in vars(args).items() if k != "json"}
        print(json.dumps({"env": ENV_ID, **settings, "rows": summary, "targets": targets}))
    else:
        print_report(args, labels, summary, targets)


if __name__ == "__main__":
    main()

"""Benchmark: the long evaluation loop against the raw environment step rate.

The PEB experiments evaluate episodes of up to 10^6 steps (Fig. 6). `tl_core.evaluation`
steps the environment with a numpy copy of the policy; this prints its steps per second
beside the same environment stepped with random actions (no policy at all), in the same run.
Target: at least half the raw rate.

    python bench/long_eval.py [--checkpoint PATH] [--env Hopper-v5] [--steps 100000]

Without a checkpoint an untrained policy is used (on Hopper it falls within a few dozen
steps, so both loops then include the same share of resets).
"""

from __future__ import annotations

import argparse
import time

from tl_core.envs.factory import make_env
from tl_core.evaluation import run_episode


def raw_rate(env_id: str, steps: int, time_aware: bool) -> float:
    env = make_env(env_id, 1_000_000, time_aware)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(1000)]
    started = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[i % 1000])
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - started)


def policy_rate(policy, env_id: str, steps: int, time_aware: bool) -> tuple[float, int]:
    env = make_env(env_id, 1_000_000, time_aware)
    done, episodes = 0, 0
    started = time.perf_counter()
    while done < steps:
        episode = run_episode(policy, _Capped(env, steps - done), 0.99, seed=episodes)
        done += episode["length"]
        episodes += 1
    return done / (time.perf_counter() - started), episodes


class _Capped:
    """Stops an episode after `limit` steps so the benchmark takes a bounded time."""

    def __init__(self, env, limit: int):
        self.env, self.limit, self.unwrapped = env, limit, env.unwrapped
        self.t = 0

    def reset(self, seed=None):
        self.t = 0
        return self.env.reset(seed=seed)

    def step(self, action):
        self.t += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated or self.t >= self.limit, info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint")
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--steps", type=int, default=100_000)
    args = parser.parse_args()
    if args.checkpoint:
        from tl_core.checkpoints import load_checkpoint

        checkpoint = load_checkpoint(args.checkpoint)
        policy, env_id = checkpoint["policy"], checkpoint["config"]["env_id"]
        time_aware = checkpoint["config"]["time_aware"]
    else:
        from tl_core.agents.normalization import RunningNormalizer
        from tl_core.agents.policy import ActionSpec, ActorCritic

        env_id, time_aware = args.env, False
        env = make_env(env_id, 1000, False)
        size = env.observation_space.shape[0]
        model = ActorCritic(size, ActionSpec.from_space(env.action_space), (64, 64))
        policy = model.numpy_policy(model.initial_row(0), RunningNormalizer(size))
    raw = raw_rate(env_id, args.steps, time_aware)
    ours, episodes = policy_rate(policy, env_id, args.steps, time_aware)
    print(f"{env_id}: raw env (random actions) {raw:9.0f} steps/s")
    print(f"{env_id}: evaluation loop         {ours:9.0f} steps/s ({episodes} episodes)")
    print(f"ratio: {ours / raw:.2f} (target >= 0.5)")


if __name__ == "__main__":
    main()

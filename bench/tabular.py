"""Benchmark: vectorised tabular Q-learning against a plain pure-Python Q-learning loop.

Both learn the Two-Goal Gridworld (T=3, gamma=0.99, random actions, decaying step size, the
standard agent) in the same run. Prints updates per second of each, the ratio (target >= 5x),
and the wall time for the three agents x 10 seeds of the `two-goal-gridworld` preset.

    python bench/tabular.py [--updates 300000]
"""

from __future__ import annotations

import argparse
import random
import time

import gymnasium as gym

import tl_core  # noqa: F401
from tl_core.agents.qlearning import QLearningConfig, VectorQLearning
from tl_core.presets import PAPER_SEEDS, get_preset, resolve
from tl_core.time_limits import Switches
from tl_core.train_tabular import train_tabular


def pure_python_q_learning(model, updates: int, seed: int) -> float:
    """Textbook Q-learning, one transition at a time; returns updates per second."""
    rng = random.Random(seed)
    n_states, n_actions = model.n_states, model.n_actions
    next_state = model.transitions.argmax(-1).tolist()
    reward = model.rewards.tolist()
    terminal = model.terminal.tolist()
    starts = [s for s in range(n_states) if model.start[s] > 0]
    q = [[0.0] * n_actions for _ in range(n_states)]
    counts = [[0] * n_actions for _ in range(n_states)]
    time_limit, gamma, decay = 3, 0.99, 0.9
    state, elapsed = rng.choice(starts), 0
    started = time.perf_counter()
    for _ in range(updates):
        action = rng.randrange(n_actions)
        s2 = next_state[state][action]
        r = reward[state][action][s2]
        elapsed += 1
        done = terminal[s2] or elapsed >= time_limit
        target = r if done else r + gamma * max(q[s2])
        counts[state][action] += 1
        q[state][action] += counts[state][action] ** -decay * (target - q[state][action])
        if done:
            state, elapsed = rng.choice(starts), 0
        else:
            state = s2
    return updates / (time.perf_counter() - started)


def vectorised_q_learning(model, updates: int, seeds) -> float:
    config = QLearningConfig(
        time_limit=3, gamma=0.99, step_size=1.0, step_size_decay=0.9, n_envs=256
    )
    learner = VectorQLearning(model, config, seeds)
    steps = max(1, updates // (len(seeds) * config.n_envs))
    started = time.perf_counter()
    learner.run(steps)
    return learner.updates / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=300_000)
    args = parser.parse_args()
    model = gym.make("tl/TwoGoalGridworld-v0").unwrapped.model

    baseline = pure_python_q_learning(model, args.updates, seed=0)
    ours = vectorised_q_learning(model, args.updates * 10, PAPER_SEEDS)
    print(f"pure-Python Q-learning : {baseline:12,.0f} updates/s")
    print(f"vectorised Q-learning  : {ours:12,.0f} updates/s (10 seeds x 256 episodes)")
    print(f"ratio                  : {ours / baseline:12.1f}x (target >= 5x)")

    config, _ = resolve(get_preset("two-goal-gridworld"), [])
    started = time.perf_counter()
    for agent in ("standard", "ta", "peb"):
        result = train_tabular(Switches.parse(agent).apply(config), PAPER_SEEDS)
        print(
            f"two-goal-gridworld {agent:<8}: {result['metrics']['seconds']:.2f} s, "
            f"{result['metrics']['updates']:,} updates"
        )
    print(f"3 agents x 10 seeds to convergence: {time.perf_counter() - started:.2f} s")


if __name__ == "__main__":
    main()

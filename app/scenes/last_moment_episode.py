"""One Last Moment episode as it is played in the scene: the greedy policy of a learned table
(or an action drawn from a learned stochastic policy), one step at a time, and the text
written above the agent."""

from __future__ import annotations

import numpy as np

from tl_core.envs.last_moment import JUMP, STATE_A, STATE_B


def table_row(table: np.ndarray, time_aware: bool, state: int, remaining: int) -> np.ndarray:
    """The entries of `state` with `remaining` steps left, per action."""
    return table[remaining, state] if time_aware else table[state]


def greedy_action(table: np.ndarray, time_aware: bool, state: int, remaining: int) -> int:
    """The greedy action of a learned table in `state` with `remaining` steps left."""
    return int(np.argmax(table_row(table, time_aware, state, remaining)))


def drawn_action(
    policy: np.ndarray, time_aware: bool, state: int, remaining: int, uniform: float
) -> int:
    """An action drawn from a stochastic `policy` (probabilities) with a uniform in [0, 1)."""
    cumulative = np.cumsum(table_row(policy, time_aware, state, remaining))
    return int(min(np.searchsorted(cumulative, uniform, side="right"), len(cumulative) - 1))


def episode_text(episode: Episode) -> str:
    """What is written above the agent: the time left, the last reward, the return so far."""
    if episode.last_reward is None:
        return f"remaining time {episode.remaining}\nstarts in A"
    reward = {1.0: "jumped: +1", 0.0: "stayed: 0", -1.0: "trapped: −1"}[episode.last_reward]
    head = "time is up" if episode.remaining == 0 else f"remaining time {episode.remaining}"
    return f"{head}\n{reward} · return {episode.total:+.0f}"


class Episode:
    """One agent's episode as it is played: state, steps left, return, where the marker is."""

    def __init__(self, time_limit: int) -> None:
        self.reset(time_limit, seed_index=0)

    def reset(self, time_limit: int, seed_index: int) -> None:
        self.time_limit, self.seed_index = time_limit, seed_index
        self.state, self.remaining, self.total = STATE_A, time_limit, 0.0
        self.last_reward: float | None = None
        self.finished_for = 0  # steps shown since the episode ended
        self.move: str | None = None  # "jump" or "hop" (a step in place), while under way
        self.move_started = 0.0

    def step(self, table: np.ndarray, time_aware: bool, now: float) -> None:
        """Take the greedy action of `table` (`take`)."""
        self.take(greedy_action(table, time_aware, self.state, self.remaining), now)

    def take(self, action: int, now: float) -> None:
        """A jump from A to B (+1), or a stay in place (0 in A, −1 in the trap B), animated
        from `now`."""
        if self.state == STATE_A and action == JUMP:
            self.state, self.last_reward, self.move = STATE_B, 1.0, "jump"
        else:
            self.last_reward = 0.0 if self.state == STATE_A else -1.0
            self.move = "hop"
        self.move_started = now
        self.total += self.last_reward
        self.remaining -= 1

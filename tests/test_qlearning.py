"""Tabular Q-learning with TA and PEB against the exact solutions and the paper's claims."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import tl_core  # noqa: F401
from tl_core import exact
from tl_core.agents.qlearning import QLearningConfig, VectorQLearning
from tl_core.envs.tabular import TabularModel
from tl_core.presets import PAPER_SEEDS, get_preset, resolve
from tl_core.time_limits import Switches
from tl_core.train_tabular import train_tabular

TWO_GOAL = gym.make("tl/TwoGoalGridworld-v0").unwrapped.model
LAST_MOMENT = gym.make("tl/LastMoment-v0").unwrapped.model
UP, DOWN, LEFT, RIGHT, STAY = range(5)


def preset_learner(name, agent, seeds=PAPER_SEEDS, **overrides):
    config, _ = resolve(get_preset(name), [f"{k}={v}" for k, v in overrides.items()])
    model = gym.make(config.env_id).unwrapped.model
    learner = VectorQLearning(model, Switches.parse(agent).apply(config), seeds)
    learner.run(config.steps)
    return learner


@pytest.fixture(scope="module")
def two_goal():
    return {
        agent: preset_learner("two-goal-gridworld", agent) for agent in ("standard", "ta", "peb")
    }


@pytest.mark.parametrize("time_limit", [2, 3, 5])
def test_time_aware_q_learning_waits_for_the_last_moment(time_limit):
    learner = preset_learner("last-moment", "ta", time_limit=time_limit)
    for table in learner.q:  # every seed
        plan = [int(table[tau, 0].argmax()) for tau in range(time_limit, 0, -1)]
        assert plan == [0] * (time_limit - 1) + [1]  # stay T-1 times, then jump


def test_standard_agent_values_beside_the_goals_are_49_and_19(two_goal):
    v = two_goal["standard"].q[:, 0].max(-1).mean(0).reshape(5, 5)
    assert v[0, 3] == pytest.approx(49, rel=0.01) and v[1, 4] == pytest.approx(49, rel=0.01)
    assert v[3, 0] == pytest.approx(19, rel=0.01) and v[4, 1] == pytest.approx(19, rel=0.01)


def test_standard_agent_learns_the_exact_aliased_fixed_point(two_goal):
    # Measure: the seed-averaged table, every non-terminal (s, a), within 1% of the largest
    # value of the fixed point (0.49).
    fixed_point = exact.time_unaware_fixed_point(TWO_GOAL, exact.uniform_policy(TWO_GOAL), 3, 0.99)
    learned = two_goal["standard"].q[:, 0].mean(0)
    error = np.abs(learned - fixed_point)[~TWO_GOAL.terminal].max()
    assert error <= 0.01 * np.abs(fixed_point).max()


def test_time_aware_agent_learns_backward_induction_wherever_the_optimum_is_unique(two_goal):
    optimum = exact.backward_induction(TWO_GOAL, 3, 0.99)
    learned = two_goal["ta"].q.mean(0)
    checked = stays = 0
    for tau in (1, 2, 3):
        for s in np.flatnonzero(~TWO_GOAL.terminal):
            ranked = np.sort(optimum[tau, s])
            if ranked[-1] - ranked[-2] < 1e-6:
                continue  # two optimal actions: either is right
            assert learned[tau, s].argmax() == optimum[tau, s].argmax(), (tau, s)
            checked += 1
            stays += optimum[tau, s].argmax() == STAY
    assert checked > 40 and stays > 10  # it stays put where no goal is within reach


def greedy_walk(q, start, steps=20):
    state = start
    for _ in range(steps):
        if TWO_GOAL.terminal[state]:
            return state
        state = int(TWO_GOAL.transitions[state, q[state].argmax()].argmax())
    return state


def test_peb_agent_heads_for_the_50_goal_from_every_cell(two_goal):
    for table in two_goal["peb"].q[:, 0]:
        for s in np.flatnonzero(~TWO_GOAL.terminal):
            assert greedy_walk(table, s) == 4, f"cell {s} does not reach the 50 goal"


def test_two_goal_agents_differ_as_in_figure_1(two_goal):
    # The standard agent goes for the closest goal, even out of reach: from the centre-left
    # cell (2, 0) it heads down towards the 20 goal, where the PEB agent heads for the 50.
    standard = two_goal["standard"].q[:, 0].mean(0)
    peb = two_goal["peb"].q[:, 0].mean(0)
    assert greedy_walk(standard, 10) == 20 and greedy_walk(peb, 10) == 4


def test_same_config_and_seed_give_the_same_numbers_alone_or_together():
    config = QLearningConfig(time_limit=3, gamma=0.99, n_envs=8, step_size_decay=0.9, step_size=1)
    together = VectorQLearning(TWO_GOAL, config, [0, 1000, 2000])
    together.run(300)
    alone = VectorQLearning(TWO_GOAL, config, [1000])
    alone.run(300)
    again = VectorQLearning(TWO_GOAL, config, [1000])
    again.run(300)
    assert np.array_equal(alone.q, again.q)
    assert np.array_equal(together.q[1], alone.q[0])
    assert not np.array_equal(together.q[0], together.q[1])


def test_as_many_seeds_as_remaining_times_is_not_mistaken_for_a_time_aware_table():
    # 3 seeds of a time-unaware table have the shape of a time-aware table for T=2 (3 rows)
    config = QLearningConfig(time_limit=2, gamma=0.99, n_envs=16, step_size=0.5)
    learner = VectorQLearning(TWO_GOAL, config, [0, 1000, 2000])
    learner.run(30)
    together = learner.evaluate_greedy()
    for seed, policy in enumerate(learner.greedy_policy()):
        alone = exact.evaluate_policy(TWO_GOAL, policy, 2, 0.99, time_aware=False)[2]
        assert together[seed] == pytest.approx(exact.start_value(TWO_GOAL, alone))
    assert together.max() > 0


def one_step_model(reward: float) -> TabularModel:
    transitions = np.zeros((2, 1, 2))
    transitions[:, 0, 1] = 1.0
    rewards = np.zeros((2, 1, 2))
    rewards[0, 0, 1] = reward
    return TabularModel(
        transitions, rewards, np.array([False, True]), np.array([1.0, 0.0]), ("s", "end"), ("go",)
    )


def test_duplicate_updates_in_one_batch_compound_like_sequential_ones():
    # 8 episodes update the same entry towards the same target 1 in one step.
    config = QLearningConfig(time_limit=5, gamma=1.0, n_envs=8, step_size=0.1)
    learner = VectorQLearning(one_step_model(1.0), config, [0])
    learner.step()
    assert learner.q[0, 0, 0, 0] == pytest.approx(1 - 0.9**8)
    assert learner.counts[0, 0, 0, 0] == 8 and learner.updates == 8


def test_replay_buffer_learns_with_minibatches_from_stored_transitions():
    config = QLearningConfig(
        time_limit=5, gamma=1.0, step_size=0.5, replay_capacity=3, replay_batch=4
    )
    learner = VectorQLearning(one_step_model(2.0), config, [0])
    learner.run(10)
    assert learner.updates == 40
    assert learner.q[0, 0, 0, 0] == pytest.approx(2.0, abs=1e-6)


def test_queue_of_cars_time_aware_q_learning_finds_the_optimum():
    learner = preset_learner("queue-of-cars-tabular", "ta", seeds=PAPER_SEEDS[:3])
    model = learner.model
    optimum = exact.backward_induction(model, 15, 0.99)
    learned = learner.q.mean(0)
    advantage = optimum[1:, :9, 1] - optimum[1:, :9, 0]
    clear = np.abs(advantage) > 0.01
    agree = (learned[1:, :9].argmax(-1) == optimum[1:, :9].argmax(-1))[clear]
    assert agree.mean() >= 0.95


def replay_learning_speed(peb: bool, capacity: int) -> float:
    """Mean greedy return over training (the area under Fig. 7's curve), 30 seeds."""
    preset = get_preset("difficult-gridworld-replay")
    config = dataclasses.replace(
        preset.config, replay_capacity=capacity, steps=20_000, eval_every=1000
    )
    result = train_tabular(Switches(peb=peb).apply(config), preset.seeds)
    return float(np.mean(result["curve"]["return"]))


def test_replay_without_peb_is_slower_with_larger_buffers_and_peb_removes_the_effect():
    # Fig. 7. The measure: the mean, over the training curve, of the exact return of the
    # greedy policy (evaluated every 1000 of 20000 steps, averaged over 30 seeds). It is -200
    # while the goal is not found within the limit, -23 once the shortest path is learned.
    standard_small, standard_large = (replay_learning_speed(False, c) for c in (100, 10_000))
    peb_small, peb_large = (replay_learning_speed(True, c) for c in (100, 10_000))
    assert standard_small - standard_large > 50  # a large buffer learns clearly slower
    assert abs(peb_small - peb_large) < 15  # with PEB the buffer size barely matters
    assert peb_large - standard_large > 80

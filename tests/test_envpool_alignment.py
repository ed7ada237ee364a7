"""EnvPool's tasks in `ENVPOOL_TASKS` are Gymnasium's v5 MuJoCo tasks.

For every task: the same spaces and parameters, the same initial-state distribution, the same
trajectories from the same state (Gymnasium is put in EnvPool's state with `set_state`), the
same termination rule and time limit, and `GroupEnvs` presenting both backends alike.

EnvPool 1.2.5 links its own MuJoCo (3.6.0); Gymnasium here steps mujoco 4.0.1 (constraints.txt).
On the tasks without a free joint the two agree to ~1e-13, up to a solver's tolerance where a
contact or joint limit engages, and only chaos makes them drift apart. On the three with a free
joint (Ant, Humanoid, HumanoidStandup) they differ by 1e-6 to 1e-4 after one step, and Ant's
contacts amplify that ~1000x a step. Replaying the same EnvPool trajectories through Gymnasium
on mujoco 3.6.0 matches those three to 1e-12 over 20 steps (1e-8 over 50), contact forces
included: the gap is MuJoCo's version, not a different task. So they are compared for fewer
steps, at the tolerances in SPECS, and their reward rule is checked over 50 steps on EnvPool's
own trajectories (test_reward_rule_on_envpool_trajectories).

Two info quirks, in no observation or reward: EnvPool's reset info reports 0 for x_position and
y_position, and its Ant x_position is the torso's (from the last substep's kinematics) and its
Humanoid one the centre of mass's, where Gymnasium reports qpos[0]. Every task is invariant under
horizontal translation (a flat infinite floor; the observation leaves x (and y) out; rewards use
velocities), so the left-out coordinates are set to 0 here and positions are not compared.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest

from tl_core.envs.vector import ENVPOOL_TASKS, GroupEnvs
from tl_core.time_limits import remaining_time_feature

envpool = pytest.importorskip("envpool")

TASKS = sorted(ENVPOOL_TASKS)
N_RESETS = 200  # per side, for the initial-state statistics
N_SE = 5.0  # standard errors a statistic may differ by (see test_same_initial_state_distribution)


@dataclass(frozen=True)
class Spec:
    hidden: int  # leading qpos coordinates the observation leaves out (x, or x and y)
    qpos_noise: float  # uniform, as in reset_model of gymnasium/envs/mujoco/*_v5.py
    qvel_noise: float
    qvel_kind: str  # "uniform" or "normal"
    horizon: int  # steps the free-running trajectories are compared for
    tol: float  # |EnvPool - Gymnasium| <= tol * (1 + |Gymnasium|), observations and terms
    terms: tuple[tuple[str, str], ...] = ()  # (EnvPool info key, Gymnasium info key)
    constant_terms: tuple[tuple[str, float], ...] = ()  # EnvPool terms Gymnasium adds as constants
    contact_forces: tuple[int, float] | None = None  # (first obs dim, its own tol)


VELOCITY = (("x_velocity", "x_velocity"),)
PLANAR = (("x_velocity", "x_velocity"), ("y_velocity", "y_velocity"))
# Horizon and tol per task, from the worst |EnvPool - Gymnasium| / (1 + |Gymnasium|) over 512
# seeds of random actions within the horizon (observations, reward terms), with 5-10x margin:
#   InvertedPendulum 0 (bit-identical), InvertedDoublePendulum 7e-15, Swimmer 2e-13,
#     Walker2d 6e-13, Hopper 2e-7: 50 steps at 1e-6
#   Reacher 5e-7 once the elbow's joint limit engages: its whole 50-step episode at 1e-5
#   HalfCheetah 1e-6 from a contact onset by step 8, then chaos (8e-6 at 30, 5e-5 at 40):
#     20 steps at 1e-5
#   Humanoid 2e-4, 3e-4 on velocities (differences of positions over dt = 0.015): 5 steps, 3e-3
#   Ant 8e-6 after one step, 6e-3 after two (contacts), O(1) after three: 1 step at 1e-4
#   HumanoidStandup 1e-4 after one step but 2e-2 on the contact forces of a body lying on the
#     floor (many contacts, whose split of the force PGS leaves loose): 1 step at 1e-3, 0.1 on
#     those forces. Rewards are float32 in EnvPool, so they get at least 1e-6.
SPECS: dict[str, Spec] = {
    "Ant-v5": Spec(
        2, 0.1, 0.1, "normal", horizon=1, tol=1e-4,
        terms=(
            ("reward_forward", "reward_forward"), ("reward_ctrl", "reward_ctrl"),
            ("reward_contact", "reward_contact"), ("reward_survive", "reward_survive"), *PLANAR,
        ),
    ),
    "HalfCheetah-v5": Spec(
        1, 0.1, 0.1, "normal", horizon=20, tol=1e-5,
        terms=(("reward_run", "reward_forward"), ("reward_ctrl", "reward_ctrl"), *VELOCITY),
    ),
    "Hopper-v5": Spec(1, 0.005, 0.005, "uniform", horizon=50, tol=1e-6, terms=VELOCITY),
    "Humanoid-v5": Spec(
        2, 0.01, 0.01, "uniform", horizon=5, tol=3e-3,
        terms=(
            ("reward_linvel", "reward_forward"), ("reward_quadctrl", "reward_ctrl"),
            ("reward_alive", "reward_survive"), ("reward_impact", "reward_contact"), *PLANAR,
        ),
    ),
    "HumanoidStandup-v5": Spec(
        2, 0.01, 0.01, "uniform", horizon=1, tol=1e-3,
        terms=(
            ("reward_linup", "reward_linup"), ("reward_quadctrl", "reward_quadctrl"),
            ("reward_impact", "reward_impact"),
        ),
        constant_terms=(("reward_alive", 1.0),),  # Gymnasium's reward adds a bare + 1
        contact_forces=(270, 0.1),  # cfrc_ext of the 13 bodies, after 22 + 23 + 130 + 78 + 17
    ),
    "InvertedDoublePendulum-v5": Spec(0, 0.1, 0.1, "normal", horizon=50, tol=1e-6),
    "InvertedPendulum-v5": Spec(0, 0.01, 0.01, "uniform", horizon=50, tol=1e-6),
    "Reacher-v5": Spec(
        0, 0.1, 0.005, "uniform", horizon=50, tol=1e-5,
        terms=(("reward_dist", "reward_dist"), ("reward_ctrl", "reward_ctrl")),
    ),
    "Swimmer-v5": Spec(
        2, 0.1, 0.1, "uniform", horizon=50, tol=1e-6,
        terms=(("reward_fwd", "reward_forward"), ("reward_ctrl", "reward_ctrl"), *PLANAR),
    ),
    "Walker2d-v5": Spec(1, 0.005, 0.005, "uniform", horizon=50, tol=1e-6, terms=VELOCITY),
}  # fmt: skip


def test_specs_cover_every_envpool_task():
    assert set(SPECS) == set(ENVPOOL_TASKS)


def make_pool(task: str, seeds, max_episode_steps: int | None = None):
    steps = max_episode_steps or gym.spec(task).max_episode_steps
    return envpool.make_gymnasium(
        task, num_envs=len(seeds), env_seed=list(seeds), num_threads=1, max_episode_steps=steps
    )


def in_id_order(values: np.ndarray, info: dict) -> np.ndarray:
    return np.asarray(values)[np.argsort(info["env_id"])]


def state_of(task: str, obs: np.ndarray, nq: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """qpos and qvel behind an observation, with the coordinates it leaves out set to 0."""
    qpos, qvel = np.zeros(nq), np.zeros(nv)
    if task == "Reacher-v5":  # cos θ, sin θ, target xy, θ', fingertip - target (target qvel 0)
        qpos[:2] = np.arctan2(obs[2:4], obs[:2])
        qpos[2:] = obs[4:6]
        qvel[:2] = obs[6:8]
    elif task == "InvertedDoublePendulum-v5":  # cart x, sin θ, cos θ, qvel, constraint force
        qpos[0] = obs[0]
        qpos[1:] = np.arctan2(obs[1:3], obs[3:5])
        qvel[:] = obs[5:8]
    else:
        hidden = SPECS[task].hidden
        qpos[hidden:] = obs[: nq - hidden]
        qvel[:] = obs[nq - hidden : nq - hidden + nv]
    return qpos, qvel


def gym_env_in(task: str, obs: np.ndarray) -> gym.Env:
    """A Gymnasium env (with its TimeLimit) put in the state EnvPool observed."""
    env = gym.make(task)
    env.reset(seed=0)
    model = env.unwrapped.model
    env.unwrapped.set_state(*state_of(task, obs, model.nq, model.nv))
    return env


# 1. Spaces ---------------------------------------------------------------------------------


@pytest.mark.parametrize("task", TASKS)
def test_same_spaces(task):
    pool = make_pool(task, [0])
    env = gym.make(task)
    try:
        assert pool.observation_space.shape == env.observation_space.shape
        assert pool.observation_space.dtype == env.observation_space.dtype
        np.testing.assert_array_equal(pool.observation_space.low, env.observation_space.low)
        np.testing.assert_array_equal(pool.observation_space.high, env.observation_space.high)
        assert pool.action_space.shape == env.action_space.shape
        # EnvPool's Box is float64 (the model's ctrlrange); Gymnasium rounds it to float32.
        ctrlrange = env.unwrapped.model.actuator_ctrlrange
        np.testing.assert_array_equal(pool.action_space.low, ctrlrange[:, 0])
        np.testing.assert_array_equal(pool.action_space.high, ctrlrange[:, 1])
        dtype = env.action_space.dtype
        np.testing.assert_array_equal(pool.action_space.low.astype(dtype), env.action_space.low)
        np.testing.assert_array_equal(pool.action_space.high.astype(dtype), env.action_space.high)
        config = envpool.make_spec(task).config
        assert config.frame_skip == env.unwrapped.frame_skip
        assert config.max_episode_steps == env.spec.max_episode_steps
    finally:
        pool.close()
        env.close()


def gym_defaults(task: str) -> dict:
    """Gymnasium's v5 task parameters: its constructor's defaults."""
    env = gym.make(task)
    init = inspect.signature(type(env.unwrapped).__init__)
    env.close()
    return {k: p.default for k, p in init.parameters.items() if k not in ("self", "kwargs")}


# Gymnasium parameters that EnvPool names otherwise, and those checked by behaviour instead.
RENAMED = {
    "reward_dist_weight": "dist_cost_weight",
    "reward_control_weight": "ctrl_cost_weight",
    "impact_cost_weight": "contact_cost_weight",
    "impact_cost_range": "contact_cost_range",
    "uph_cost_weight": "forward_reward_weight",
}
BY_BEHAVIOUR = {"default_camera_config", "main_body"} | {
    f"include_{part}_in_observation" for part in ("cinert", "cvel", "qfrc_actuator", "cfrc_ext")
}


@pytest.mark.parametrize("task", TASKS)
def test_same_task_parameters(task):
    """EnvPool's defaults are Gymnasium's: weights, health ranges, noise, model file."""
    config = envpool.make_spec(task).config._asdict()
    for name, value in gym_defaults(task).items():
        if name in BY_BEHAVIOUR:
            continue
        name = RENAMED.get(name, name)
        if name.endswith("_range"):  # EnvPool keeps the finite bounds as _min and _max
            stem = name.removesuffix("_range")
            bounds = (config.get(f"{stem}_min", -np.inf), config.get(f"{stem}_max", np.inf))
            assert bounds == tuple(value), f"{task} {name}"
        else:
            assert name in config, f"{task}: EnvPool has no {name}"
            assert config[name] == value, f"{task} {name}: {config[name]} != {value}"


# 2. Initial-state distribution -------------------------------------------------------------


def sample_std_se(x: np.ndarray) -> np.ndarray:
    """Standard error of each column's sample std: σ·sqrt((κ - 1) / 4n), κ its kurtosis."""
    centred = x - x.mean(axis=0)
    var = (centred**2).mean(axis=0)
    kurtosis = np.divide((centred**4).mean(axis=0), var**2, out=np.ones_like(var), where=var > 0)
    return np.sqrt(var) * np.sqrt(np.maximum(kurtosis - 1.0, 0.0) / (4 * len(x)))


def assert_same_distribution(a: np.ndarray, b: np.ndarray, what: str) -> None:
    n = len(a)
    mean_tol = N_SE * np.sqrt((a.var(axis=0, ddof=1) + b.var(axis=0, ddof=1)) / n) + 1e-12
    mean_gap = np.abs(a.mean(axis=0) - b.mean(axis=0))
    bad = np.flatnonzero(mean_gap > mean_tol)
    assert not len(bad), f"{what}: means differ in dims {bad}: {mean_gap[bad]} > {mean_tol[bad]}"
    std_tol = N_SE * np.hypot(sample_std_se(a), sample_std_se(b)) + 1e-12
    std_gap = np.abs(a.std(axis=0, ddof=1) - b.std(axis=0, ddof=1))
    bad = np.flatnonzero(std_gap > std_tol)
    assert not len(bad), f"{what}: stds differ in dims {bad}: {std_gap[bad]} > {std_tol[bad]}"


def assert_noise(x: np.ndarray, centre: np.ndarray, scale: float, kind: str, what: str) -> None:
    """Columns of x are centre + uniform(-scale, scale) or centre + scale * normal."""
    n = len(x)
    std, excess_kurtosis = (scale / np.sqrt(3.0), -1.2) if kind == "uniform" else (scale, 0.0)
    np.testing.assert_allclose(
        x.mean(axis=0), centre, rtol=0, atol=N_SE * std / np.sqrt(n), err_msg=f"{what} mean"
    )
    std_se = std * np.sqrt((excess_kurtosis + 2.0) / (4 * n))
    np.testing.assert_allclose(
        x.std(axis=0, ddof=1), std, rtol=0, atol=N_SE * std_se, err_msg=f"{what} std"
    )
    if kind == "uniform":
        assert np.all(np.abs(x - centre) <= scale + 1e-12), f"{what} outside init ± {scale}"


@pytest.mark.parametrize("task", TASKS)
def test_same_initial_state_distribution(task):
    """Means and stds of every observation dim agree within N_SE = 5 standard errors.

    The mean's standard error is sqrt((s1² + s2²) / n); the sample std's is σ·sqrt((κ-1)/4n)
    with κ the dim's kurtosis (1.8 for uniform noise, 3 for normal), estimated from the data so
    that derived dims (contact forces, inertias) get their own. At 5 standard errors a sound
    task fails one of its <= 700 comparisons with probability < 1e-3 (and the seeds are fixed).
    With n = 200 that still catches a noise scale off by 25% or a uniform/normal mix-up.
    The decoded states are also checked against reset_model's noise itself.
    """
    spec = SPECS[task]
    pool = make_pool(task, range(N_RESETS))
    env = gym.make(task)
    try:
        ep_obs, info = pool.reset()
        ep_obs = in_id_order(ep_obs, info)
        gym_obs = np.stack([env.reset(seed=10_000 + s)[0] for s in range(N_RESETS)])
        assert_same_distribution(ep_obs, gym_obs, f"{task} initial observations")

        model = env.unwrapped.model
        init_qpos, init_qvel = env.unwrapped.init_qpos, env.unwrapped.init_qvel
        for name, obs in (("EnvPool", ep_obs), ("Gymnasium", gym_obs)):
            states = [state_of(task, o, model.nq, model.nv) for o in obs]
            qpos = np.stack([s[0] for s in states])
            qvel = np.stack([s[1] for s in states])
            what = f"{task} {name}"
            if task == "Reacher-v5":
                # Arm angles uniform, the target uniform in the disc of radius 0.2 (std 0.1,
                # kurtosis 2), the target's velocity 0.
                assert_noise(qpos[:, :2], init_qpos[:2], 0.1, "uniform", f"{what} arm qpos")
                assert_noise(qvel[:, :2], init_qvel[:2], 0.005, "uniform", f"{what} arm qvel")
                goal = qpos[:, 2:]
                assert np.all(np.linalg.norm(goal, axis=1) < 0.2)
                np.testing.assert_allclose(goal.mean(axis=0), 0, atol=N_SE * 0.1 / N_RESETS**0.5)
                se = 0.1 * np.sqrt(1 / (4 * N_RESETS))
                np.testing.assert_allclose(goal.std(axis=0, ddof=1), 0.1, atol=N_SE * se)
                continue
            hidden = spec.hidden
            q = f"{what} qpos[{hidden}:]"
            assert_noise(qpos[:, hidden:], init_qpos[hidden:], spec.qpos_noise, "uniform", q)
            assert_noise(qvel, init_qvel, spec.qvel_noise, spec.qvel_kind, f"{what} qvel")
    finally:
        pool.close()
        env.close()


# 3. Trajectories from the same state -------------------------------------------------------


@pytest.mark.parametrize("task", TASKS)
def test_same_trajectories_from_the_same_state(task):
    """Gymnasium put in EnvPool's initial states and stepped with EnvPool's actions.

    Observations, rewards, the reward terms both report, terminated and truncated agree for the
    task's horizon (Reacher's 50 steps reach its time limit, so truncation is compared too).
    """
    spec = SPECS[task]
    n = 8
    pool = make_pool(task, range(n))
    obs, info = pool.reset()
    obs = in_id_order(obs, info)
    envs = [gym_env_in(task, o) for o in obs]
    for i, env in enumerate(envs):  # the same observation function at the start
        np.testing.assert_allclose(env.unwrapped._get_obs(), obs[i], rtol=0, atol=1e-12)
    low, high = pool.action_space.low, pool.action_space.high
    rng = np.random.default_rng(0)
    alive = np.ones(n, dtype=bool)
    tol = {"rtol": spec.tol, "atol": spec.tol}
    reward_tol = {"rtol": max(spec.tol, 1e-6), "atol": max(spec.tol, 1e-6)}  # float32 rewards
    split, contact_tol = spec.contact_forces or (len(obs[0]), spec.tol)
    try:
        for t in range(1, spec.horizon + 1):
            actions = rng.uniform(low, high, size=(n, *low.shape))
            out = pool.step(actions)
            ep_obs, ep_rew, ep_term, ep_trunc = (in_id_order(o, out[4]) for o in out[:4])
            ep_info = {k: in_id_order(v, out[4]) for k, v in out[4].items() if np.ndim(v)}
            for i in np.flatnonzero(alive):
                g_obs, g_rew, g_term, g_trunc, g_info = envs[i].step(actions[i])
                where = f"{task} env {i} step {t}"
                np.testing.assert_allclose(ep_obs[i][:split], g_obs[:split], err_msg=where, **tol)
                np.testing.assert_allclose(
                    ep_obs[i][split:], g_obs[split:], rtol=contact_tol, atol=contact_tol,
                    err_msg=f"{where} contact forces",
                )  # fmt: skip
                np.testing.assert_allclose(ep_rew[i], g_rew, err_msg=where, **reward_tol)
                for ep_key, gym_key in spec.terms:
                    np.testing.assert_allclose(
                        ep_info[ep_key][i], g_info[gym_key], err_msg=f"{where} {ep_key}", **tol
                    )
                for ep_key, value in spec.constant_terms:
                    assert ep_info[ep_key][i] == value, where
                assert (bool(ep_term[i]), bool(ep_trunc[i])) == (g_term, g_trunc), where
                alive[i] = not (g_term or g_trunc)
            if not alive.any():
                break
    finally:
        pool.close()
        for env in envs:
            env.close()


FREE_JOINT_TASKS = ["Ant-v5", "Humanoid-v5", "HumanoidStandup-v5"]
CONTACT_FORCES_FROM = {"Ant-v5": 27, "Humanoid-v5": 270, "HumanoidStandup-v5": 270}


@pytest.mark.parametrize("task", FREE_JOINT_TASKS)
def test_reward_rule_on_envpool_trajectories(task):
    """Where trajectories part after a step or five, Gymnasium's reward rule on EnvPool's own.

    Each term is recomputed from what EnvPool reports (its observation, which holds the height
    and the bodies' contact forces, its x_velocity, the action) with Gymnasium's weights; the
    reward is their sum and termination the health rule. 50 steps of random actions reach
    contacts, falls and, for Ant, clipped contact forces.
    """
    p = gym_defaults(task)
    n = 8
    pool = make_pool(task, range(200, 200 + n))
    rng = np.random.default_rng(3)
    low, high = pool.action_space.low, pool.action_space.high
    alive = np.ones(n, dtype=bool)
    tol = {"rtol": 1e-9, "atol": 1e-9}
    env = gym.make(task)
    timestep = env.unwrapped.model.opt.timestep
    env.close()
    try:
        pool.reset()
        for t in range(1, 51):
            actions = rng.uniform(low, high, size=(n, *low.shape))
            out = pool.step(actions)
            obs, rew, term = (in_id_order(o, out[4]) for o in out[:3])
            info = {k: in_id_order(v, out[4]) for k, v in out[4].items() if np.ndim(v)}
            for i in np.flatnonzero(alive):
                o, a, where = obs[i], actions[i], f"{task} env {i} step {t}"
                forces = o[CONTACT_FORCES_FROM[task] :]
                ctrl = -p["ctrl_cost_weight"] * np.sum(a**2)
                if task == "HumanoidStandup-v5":
                    impact = p["impact_cost_weight"] * np.sum(forces**2)
                    height = o[0]
                    terms = {
                        "reward_linup": p["uph_cost_weight"] * height / timestep,
                        "reward_quadctrl": ctrl,
                        "reward_impact": -np.clip(impact, *p["impact_cost_range"]),
                    }
                    total, healthy = sum(terms.values()) + 1.0, True
                else:
                    low_z, high_z = p["healthy_z_range"]
                    if task == "Ant-v5":
                        healthy = bool(np.isfinite(o).all() and low_z <= o[0] <= high_z)
                        assert np.all(np.abs(forces) <= p["contact_force_range"][1]), where
                        contact = p["contact_cost_weight"] * np.sum(forces**2)
                        names = ("reward_forward", "reward_ctrl", "reward_contact")
                    else:
                        healthy = bool(low_z < o[0] < high_z)
                        cost = p["contact_cost_weight"] * np.sum(forces**2)
                        contact = np.clip(cost, *p["contact_cost_range"])
                        names = ("reward_linvel", "reward_quadctrl", "reward_impact")
                    survive = "reward_survive" if task == "Ant-v5" else "reward_alive"
                    terms = {
                        names[0]: p["forward_reward_weight"] * info["x_velocity"][i],
                        names[1]: ctrl,
                        names[2]: -contact,
                        survive: p["healthy_reward"] * healthy,
                    }
                    total = sum(terms.values())
                for key, value in terms.items():
                    np.testing.assert_allclose(info[key][i], value, err_msg=f"{where} {key}", **tol)
                np.testing.assert_allclose(rew[i], total, rtol=1e-6, atol=1e-6, err_msg=where)
                assert bool(term[i]) == (not healthy), where
                alive[i] = healthy
    finally:
        pool.close()


# 4. Termination ----------------------------------------------------------------------------


@pytest.mark.parametrize("task", ["Hopper-v5", "Walker2d-v5"])
def test_unhealthy_step_terminates_without_healthy_reward(task):
    """Random actions until each Gymnasium episode falls; EnvPool falls on the same step.

    v5 pays the healthy reward only while healthy, so the falling step's reward is
    forward - ctrl; EnvPool's own reward is checked against its own x_velocity too. These
    episodes fall after 8 to 80 steps (384 seeds tried), with states agreeing to 3e-8.
    """
    n = 8
    pool = make_pool(task, range(100, 100 + n))
    config = envpool.make_spec(task).config
    obs, info = pool.reset()
    envs = [gym_env_in(task, o) for o in in_id_order(obs, info)]
    rng = np.random.default_rng(1)
    ended_at = np.zeros(n, dtype=int)
    try:
        for t in range(1, 301):
            actions = rng.uniform(-1.0, 1.0, size=(n, *pool.action_space.shape))
            out = pool.step(actions)
            ep_obs, ep_rew, ep_term = (in_id_order(o, out[4]) for o in out[:3])
            ep_vel = in_id_order(out[4]["x_velocity"], out[4])
            for i in np.flatnonzero(ended_at == 0):
                g_obs, g_rew, g_term, _, g_info = envs[i].step(actions[i])
                where = f"{task} env {i} step {t}"
                np.testing.assert_allclose(ep_obs[i], g_obs, rtol=1e-6, atol=1e-6, err_msg=where)
                assert bool(ep_term[i]) == g_term, where
                np.testing.assert_allclose(ep_rew[i], g_rew, rtol=1e-6, atol=1e-6, err_msg=where)
                healthy = config.healthy_reward * (not g_term)
                assert g_info["reward_survive"] == healthy, where
                own = (
                    config.forward_reward_weight * ep_vel[i]
                    + healthy
                    - config.ctrl_cost_weight * np.sum(actions[i] ** 2)
                )
                np.testing.assert_allclose(ep_rew[i], own, rtol=1e-6, atol=1e-6, err_msg=where)
                if g_term:
                    ended_at[i] = t
            if ended_at.all():
                break
        assert ended_at.all(), f"{task}: episodes {np.flatnonzero(ended_at == 0)} never fell"
    finally:
        pool.close()
        for env in envs:
            env.close()


# 5. Time limit -----------------------------------------------------------------------------


@pytest.mark.parametrize("task", TASKS)
def test_time_limit_truncates_at_T(task):
    """With zero actions no task ends early (none falls within 7 steps), so only the limit."""
    limit, n = 5, 4
    pool = make_pool(task, range(n), max_episode_steps=limit)
    env = gym.make(task, max_episode_steps=limit)
    env.reset(seed=0)
    zeros = np.zeros((n, *pool.action_space.shape))
    try:
        pool.reset()
        for t in range(1, limit + 1):
            _, _, terminated, truncated, info = pool.step(zeros)
            _, _, g_term, g_trunc, _ = env.step(zeros[0])
            assert not terminated.any() and not g_term, f"{task} step {t}"
            assert np.all(truncated == (t == limit)) and g_trunc == (t == limit), f"step {t}"
            assert np.all(info["elapsed_step"] == t)
    finally:
        pool.close()
        env.close()


# 6. GroupEnvs on both backends ---------------------------------------------------------------


def gym_reference(task: str, seeds, limit: int, steps: int, actions: np.ndarray):
    """Each seed's Gymnasium observations: reset, `steps` steps, the next reset, one step."""
    rows = []
    for seed in seeds:
        env = gym.make(task, max_episode_steps=limit)
        trajectory = [env.reset(seed=seed)[0]]
        trajectory += [env.step(actions)[0] for _ in range(steps)]
        trajectory += [env.reset()[0], env.step(actions)[0]]
        env.close()
        rows.append(trajectory)
    return np.stack(rows, axis=1)  # (steps + 3, envs, obs)


def envpool_reference(task: str, seeds, limit: int, steps: int, actions: np.ndarray):
    """The same from one EnvPool pool: after the limit its next step returns the next reset."""
    pool = make_pool(task, seeds, max_episode_steps=limit)
    obs, info = pool.reset()
    trajectory = [in_id_order(obs, info)]
    for _ in range(steps + 2):
        out = pool.step(np.tile(actions, (len(seeds), 1)))
        trajectory.append(in_id_order(out[0], out[4]))
    pool.close()
    return np.stack(trajectory)


@pytest.mark.parametrize("backend", ["envpool", "gymnasium"])
@pytest.mark.parametrize("task", TASKS)
def test_group_envs_time_feature_and_same_step_autoreset(task, backend):
    limit = 3
    seeds, n_envs = [0, 10], 2
    env_seeds = [seed + j for seed in seeds for j in range(n_envs)]
    group = GroupEnvs(task, seeds, n_envs, limit, time_aware=True, backend=backend)
    pool = make_pool(task, [0])
    action = np.zeros(group.single_action_space.shape)
    reference = (envpool_reference if backend == "envpool" else gym_reference)(
        task, env_seeds, limit, limit, action
    )
    try:
        space = group.single_observation_space
        assert space.shape == (pool.observation_space.shape[0] + 1,)
        np.testing.assert_array_equal(space.low, np.append(pool.observation_space.low, -1.0))
        np.testing.assert_array_equal(space.high, np.append(pool.observation_space.high, 1.0))
        other = "gymnasium" if backend == "envpool" else "envpool"
        twin = GroupEnvs(task, seeds, n_envs, limit, time_aware=True, backend=other)
        assert twin.single_observation_space == space
        assert twin.single_action_space == group.single_action_space
        twin.close()

        obs = group.reset()
        assert obs.shape == (len(env_seeds), *space.shape)
        np.testing.assert_array_equal(obs[:, -1], 1.0)
        np.testing.assert_array_equal(obs[:, :-1], reference[0])
        actions = np.tile(action, (len(env_seeds), 1))
        for t in range(1, limit + 1):
            result = group.step(actions)
            assert not result.terminated.any()
            if t < limit:
                assert not result.truncated.any() and result.final_observations == {}
                np.testing.assert_array_equal(result.observations[:, :-1], reference[t])
                np.testing.assert_array_equal(
                    result.observations[:, -1], remaining_time_feature(t, limit)
                )
                continue
            assert result.truncated.all()
            assert sorted(result.final_observations) == list(range(len(env_seeds)))
            for row, final in result.final_observations.items():
                np.testing.assert_array_equal(final[:-1], reference[t][row])
                assert final[-1] == remaining_time_feature(limit, limit) == -1.0
            # The next episode's first observation, with its clock back at +1.
            np.testing.assert_array_equal(result.observations[:, :-1], reference[t + 1])
            np.testing.assert_array_equal(result.observations[:, -1], 1.0)
        after = group.step(actions)  # a step of the new episodes, not a second reset
        np.testing.assert_array_equal(after.observations[:, :-1], reference[limit + 2])
        np.testing.assert_array_equal(after.observations[:, -1], remaining_time_feature(1, limit))
        assert not (after.terminated | after.truncated).any()
    finally:
        group.close()
        pool.close()


@pytest.mark.parametrize("backend", ["envpool", "gymnasium"])
def test_group_envs_autoreset_on_termination(backend):
    """Hoppers fall within the limit: a fallen row restarts in the same step, its clock at +1."""
    limit = 1000
    group = GroupEnvs("Hopper-v5", [3], 4, limit, time_aware=True, backend=backend)
    config = envpool.make_spec("Hopper-v5").config
    init_height = gym.make("Hopper-v5").unwrapped.init_qpos[1]
    rng = np.random.default_rng(2)
    elapsed = np.zeros(group.size, dtype=int)
    falls = 0
    try:
        group.reset()
        for _ in range(200):
            result = group.step(rng.uniform(-1.0, 1.0, size=(group.size, 3)))
            elapsed += 1
            ended = np.flatnonzero(result.terminated)
            assert not result.truncated.any()
            assert sorted(result.final_observations) == ended.tolist()
            for row in ended:
                final = result.final_observations[row]
                height, angle, speeds = final[0], final[1], final[5:-1]
                fell = height <= config.healthy_z_min or not (
                    config.healthy_angle_min < angle < config.healthy_angle_max
                )
                assert fell or np.any(np.abs(speeds) == 10.0)  # or a clipped speed past 100
                assert final[-1] == remaining_time_feature(elapsed[row], limit)
                assert abs(result.observations[row, 0] - init_height) <= config.reset_noise_scale
            elapsed[ended] = 0
            np.testing.assert_array_equal(
                result.observations[:, -1], remaining_time_feature(elapsed, limit)
            )
            falls += len(ended)
            if falls >= 3:
                break
        assert falls >= 3, "fewer than 3 hoppers fell in 200 steps of random actions"
    finally:
        group.close()

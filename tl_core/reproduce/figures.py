"""The paper's figures: the runs each needs, what it draws, and its claims checked.

Each figure is a small class: `needs(ctx)` lists the runs (RunSpecs), `build(ctx)` draws
plotly figures from the finished runs and returns the paper's claims beside what was measured,
each with a verdict. `--quick` uses fewer seeds and shorter evaluations (the report says so);
the default settings are the paper's (seeds 0, 1000, ..., 9000), meant for a cluster.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core import exact
from tl_core.presets import get_preset, resolve
from tl_core.runs.spec import RunSpec, specs_for
from tl_core.time_limits import ALL_SWITCHES, Switches

COLORS = {s.name: s.hex_color for s in ALL_SWITCHES}
NAMES = {s.name: s.label for s in ALL_SWITCHES}


@dataclass
class ClaimResult:
    claim: str  # the paper's words
    measured: str  # what we measured
    holds: bool


@dataclass
class FigureResult:
    name: str
    title: str
    paper: str  # which figure or section of the paper
    settings: str
    claims: list[ClaimResult] = field(default_factory=list)
    figures: list[go.Figure] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class Context:
    """What the figures share: the run manager, the mode, the seeds asked for."""

    manager: Any
    quick: bool
    seeds: list[int] | None = None
    run_ids: dict[str, str] = field(default_factory=dict)  # run key -> run id

    def seeds_for(self, preset: str, quick_count: int) -> list[int]:
        if self.seeds is not None:
            return list(self.seeds)
        defaults = list(get_preset(preset).seeds)
        return defaults[:quick_count] if self.quick else defaults

    def specs(
        self,
        preset: str,
        agents: list[str],
        seeds: list[int],
        overrides: list[str] | tuple[str, ...] = (),
    ) -> list[RunSpec]:
        config, _ = resolve(get_preset(preset), list(overrides))
        kind = get_preset(preset).kind
        return [
            spec
            for agent in agents
            for spec in specs_for(preset, kind, config, Switches.parse(agent), seeds)
        ]

    def run(self, spec: RunSpec) -> dict[str, Any]:
        run_id = self.run_ids[spec.key]
        return self.manager.get(run_id)

    def curve(self, spec: RunSpec) -> list[dict[str, Any]]:
        return self.manager.curve(self.run_ids[spec.key])

    def arrays(self, spec: RunSpec) -> dict[str, np.ndarray]:
        _, arrays = self.manager.latest_snapshot(self.run_ids[spec.key])
        return arrays

    def policy(self, spec: RunSpec):
        from tl_core.agents.policy import NumpyActorCritic

        return NumpyActorCritic.from_arrays(self.arrays(spec))


def _by_agent(specs: list[RunSpec]) -> dict[str, list[RunSpec]]:
    out: dict[str, list[RunSpec]] = {}
    for spec in specs:
        out.setdefault(spec.agent, []).append(spec)
    return out


def _mean_curve(ctx: Context, specs: list[RunSpec], key: str = "return"):
    """Steps, mean and standard error over the runs' curves (aligned by point index)."""
    curves = [ctx.curve(spec) for spec in specs]
    length = min(len(c) for c in curves)
    steps = np.array([p["step"] for p in curves[0][:length]])
    values = np.array(
        [[p.get(key) if p.get(key) is not None else np.nan for p in c[:length]] for c in curves],
        dtype=float,
    )
    mean = np.nanmean(values, 0)
    stderr = (
        np.nanstd(values, 0, ddof=1) / np.sqrt(len(curves))
        if len(curves) > 1
        else np.zeros_like(mean)
    )
    return steps, mean, stderr


def _band(fig, steps, mean, stderr, agent: str, name: str, row=None, col=None, legend=True):
    color = COLORS.get(agent, "#555")
    where = {} if row is None else {"row": row, "col": col}
    fig.add_trace(
        go.Scatter(
            x=np.concatenate([steps, steps[::-1]]),
            y=np.concatenate([mean + stderr, (mean - stderr)[::-1]]),
            fill="toself",
            fillcolor=color,
            opacity=0.2,
            line={"width": 0},
            hoverinfo="skip",
            showlegend=False,
        ),
        **where,
    )
    fig.add_trace(
        go.Scatter(x=steps, y=mean, name=name, line={"color": color}, showlegend=legend), **where
    )


def _model(env_id: str):
    import gymnasium as gym

    return gym.make(env_id).unwrapped.model


def _fmt(value: float) -> str:
    return f"{value:.3g}"


# -- Fig. 1: the Two-Goal Gridworld -------------------------------------------------------------


class TwoGoal:
    name, title, paper = "two-goal", "Two-Goal Gridworld", "Fig. 1, sections 2.2 and 3.1"

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("two-goal-gridworld", 10)
        return ctx.specs("two-goal-gridworld", ["standard", "ta", "peb"], self.seeds)

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        model = _model("tl/TwoGoalGridworld-v0")
        config = resolve(get_preset("two-goal-gridworld"), [])[0]
        limit, gamma = config.time_limit, config.gamma
        tables = {
            agent: np.mean([ctx.arrays(s)["q"] for s in group], 0)
            for agent, group in _by_agent(specs).items()
        }
        fixed_point = exact.time_unaware_fixed_point(
            model, exact.uniform_policy(model), limit, gamma
        )
        optimum = exact.backward_induction(model, limit, gamma)
        unlimited = exact.value_iteration(model, gamma)
        fig = make_subplots(
            2,
            3,
            subplot_titles=(
                "Standard (learned)",
                f"TA, {limit} steps left (learned)",
                "PEB (learned)",
                "time-unaware fixed point (exact)",
                "backward induction (exact)",
                "value iteration (exact)",
            ),
            vertical_spacing=0.12,
        )
        grids = [
            tables["standard"].max(-1),
            tables["ta"][limit].max(-1),
            tables["peb"].max(-1),
            fixed_point.max(-1),
            optimum[limit].max(-1),
            unlimited.max(-1),
        ]
        for index, values in enumerate(grids):
            grid = np.where(model.terminal, np.nan, values).reshape(model.grid_shape)
            fig.add_trace(
                go.Heatmap(
                    z=grid[::-1],
                    text=[["" if np.isnan(v) else f"{v:.1f}" for v in row] for row in grid[::-1]],
                    texttemplate="%{text}",
                    colorscale="Viridis",
                    zmin=-3,
                    zmax=50,
                    showscale=index == 0,
                ),
                row=index // 3 + 1,
                col=index % 3 + 1,
            )
        fig.update_layout(height=620, title="Greedy values, row 0 at the top; goals blank")
        fig.update_xaxes(showticklabels=False)
        fig.update_yaxes(showticklabels=False)

        standard = tables["standard"]
        beside = [standard[3].max(), standard[9].max(), standard[15].max(), standard[21].max()]
        error = np.abs(standard - fixed_point)[~model.terminal].max() / np.abs(fixed_point).max()
        unique = [
            (tau, s)
            for tau in range(1, limit + 1)
            for s in np.flatnonzero(~model.terminal)
            if np.sort(optimum[tau, s])[-1] - np.sort(optimum[tau, s])[-2] > 1e-6
        ]
        same = np.mean(
            [tables["ta"][tau, s].argmax() == optimum[tau, s].argmax() for tau, s in unique]
        )
        reach_50 = np.mean(
            [_walk(model, tables["peb"], s) == 4 for s in np.flatnonzero(~model.terminal)]
        )
        claims = [
            ClaimResult(
                "the greedy values of the cells adjacent to the top-right and "
                "bottom-left goals converge to 49 and 19",
                f"standard agent: {', '.join(_fmt(v) for v in beside)} (seed mean)",
                bool(np.allclose(beside, [49, 49, 19, 19], rtol=0.01)),
            ),
            ClaimResult(
                "values from out-of-reach cells leak into its value function",
                f"learned table within {error:.2%} of the exact aliased fixed point "
                f"(centre cell {standard[12].max():.1f}; exact time-limited value "
                f"{optimum[limit, 12].max():.1f})",
                bool(error <= 0.01),
            ),
            ClaimResult(
                "the time-aware agent learns the optimal policy: the closest goal "
                "when there is enough time, stay in place otherwise",
                f"greedy action equals backward induction in {same:.0%} of the "
                f"{len(unique)} (cell, remaining time) pairs with a unique optimum",
                bool(same >= 0.99),
            ),
            ClaimResult(
                "the PEB agent learns to go for the most rewarding goal",
                f"greedy walks reach the 50 goal from {reach_50:.0%} of the cells",
                bool(reach_50 == 1.0),
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"tabular Q-learning, T={limit}, gamma={gamma}, random actions, "
            f"{len(self.seeds)} seeds",
            claims,
            [fig],
        )


def _walk(model, q: np.ndarray, state: int, steps: int = 20) -> int:
    for _ in range(steps):
        if model.terminal[state]:
            break
        state = int(model.transitions[state, q[state].argmax()].argmax())
    return state


# -- section 2.1: the Last Moment problem -------------------------------------------------------


class LastMoment:
    name, title, paper = "last-moment", "The Last Moment problem", "section 2.1"
    limits = (2, 3, 5)

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("last-moment", 10)
        return [
            spec
            for limit in self.limits
            for spec in ctx.specs(
                "last-moment", ["standard", "ta"], self.seeds, [f"time_limit={limit}"]
            )
        ]

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        from tl_core.describe import greedy_p_jump

        model = _model("tl/LastMoment-v0")
        fig = make_subplots(1, len(self.limits), subplot_titles=[f"T = {t}" for t in self.limits])
        plans_ok = []
        for column, limit in enumerate(self.limits, start=1):
            group = [s for s in specs if s.config["time_limit"] == limit]
            remaining = np.arange(1, limit + 1)
            for agent in ("standard", "ta"):
                tables = [ctx.arrays(s)["q"] for s in group if s.agent == agent]
                p = np.mean(
                    [np.broadcast_to(greedy_p_jump(t, agent == "ta"), (limit,)) for t in tables], 0
                )
                fig.add_trace(
                    go.Scatter(
                        x=remaining,
                        y=p,
                        name=f"{NAMES[agent]}: learned",
                        line={"color": COLORS[agent]},
                        showlegend=column == 1,
                    ),
                    row=1,
                    col=column,
                )
                if agent == "ta":
                    plans_ok += [
                        list(t[1:, 0].argmax(-1)) == [1] + [0] * (limit - 1) for t in tables
                    ]
            unaware = exact.last_moment_time_unaware_optimum(model, limit, 1.0)
            aware = exact.backward_induction(model, limit, 1.0)[1:, 0].argmax(-1) == 1
            fig.add_trace(
                go.Scatter(
                    x=remaining,
                    y=[unaware.p_jump] * limit,
                    name="time-unaware optimum (exact)",
                    line={"color": COLORS["standard"], "dash": "dash"},
                    showlegend=column == 1,
                ),
                row=1,
                col=column,
            )
            fig.add_trace(
                go.Scatter(
                    x=remaining,
                    y=aware.astype(float),
                    name="time-aware optimum (exact)",
                    line={"color": COLORS["ta"], "dash": "dash"},
                    showlegend=column == 1,
                ),
                row=1,
                col=column,
            )
        fig.update_layout(height=360, title="P(jump in A) against the remaining time")
        fig.update_xaxes(title="remaining time")
        at_two = exact.last_moment_time_unaware_optimum(model, 2, 1.0)
        later = [exact.last_moment_time_unaware_optimum(model, t, 1.0).p_jump for t in range(3, 9)]
        claims = [
            ClaimResult(
                "the optimal stochastic strategy is to jump 50% of the time when T = 2",
                f"best time-unaware P(jump) at T=2: {at_two.p_jump:.3f} "
                f"(return {at_two.value:.3f})",
                bool(abs(at_two.p_jump - 0.5) < 1e-3),
            ),
            ClaimResult(
                "and to never jump when T > 2",
                f"best time-unaware P(jump) for T=3..8: {max(later):.3f} at most",
                bool(max(later) == 0.0),
            ),
            ClaimResult(
                "a time-aware agent can learn to stay in place for T - 1 steps and then jump",
                f"{sum(plans_ok)} of {len(plans_ok)} TA Q-learning runs (T = "
                f"{', '.join(map(str, self.limits))}) stay T-1 times then jump",
                bool(all(plans_ok)),
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"tabular Q-learning, gamma=1, random actions, {len(self.seeds)} seeds",
            claims,
            [fig],
        )


# -- Fig. 3: the Queue of Cars ------------------------------------------------------------------


class QueueOfCars:
    name, title, paper = "queue-of-cars", "Queue of Cars", "Fig. 3, section 2.3"

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("queue-of-cars-ppo", 1)
        return ctx.specs("queue-of-cars-ppo", ["ta", "standard"], self.seeds)

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        from tl_core.describe import queue_of_cars_p_dangerous
        from tl_core.shipped import queue_of_cars_agreement

        config = specs[0].config
        limit = int(config["time_limit"])
        model = _model("tl/QueueOfCars-v0")
        q = exact.backward_induction(model, limit, float(config["gamma"]))
        optimum = (q[1:, :9, 1] > q[1:, :9, 0] + 1e-9).astype(float)
        fig = make_subplots(
            1,
            3,
            subplot_titles=("TA-PPO (learned)", "PPO (learned)", "optimum (backward induction)"),
        )
        agreement = {}
        for column, agent in enumerate(("ta", "standard"), start=1):
            group = [s for s in specs if s.agent == agent]
            policies = [ctx.policy(s) for s in group]
            p = np.mean(
                [queue_of_cars_p_dangerous(pol, limit, agent == "ta") for pol in policies], 0
            )
            agreement[agent] = [
                queue_of_cars_agreement(pol, s.config)
                for pol, s in zip(policies, group, strict=True)
            ]
            fig.add_trace(
                go.Heatmap(
                    z=p,
                    x=list(range(9)),
                    y=list(range(1, limit + 1)),
                    colorscale="Greys_r",
                    zmin=0,
                    zmax=1,
                    showscale=column == 1,
                ),
                row=1,
                col=column,
            )
        fig.add_trace(
            go.Heatmap(
                z=optimum,
                x=list(range(9)),
                y=list(range(1, limit + 1)),
                colorscale="Greys_r",
                zmin=0,
                zmax=1,
                showscale=False,
            ),
            row=1,
            col=3,
        )
        fig.update_layout(height=420, title="P(dangerous) by slot (x) and remaining time (y)")
        fig.update_xaxes(title="slot")
        ta, standard = np.mean(agreement["ta"]), np.mean(agreement["standard"])
        claims = [
            ClaimResult(
                "a time-aware PPO agent can optimally adapt to the remaining time and "
                "its distance to the goal",
                f"TA-PPO agrees with the optimum on {ta:.0%} of the reachable cells "
                "with a clear optimal action",
                bool(ta >= 0.9),
            ),
            ClaimResult(
                "time-unaware agents cannot adapt to the remaining time and can only "
                "learn a fixed combination of actions based on the position",
                f"standard PPO agrees on {standard:.0%} (one action per slot at "
                "every remaining time)",
                bool(standard < ta and standard < 0.9),
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, T={limit}, {config['steps']} steps, seeds {self.seeds}",
            claims,
            [fig],
        )


# -- Fig. 4: TA on MuJoCo tasks -----------------------------------------------------------------

FIG4_TASKS = (
    "hopper",
    "walker2d",
    "halfcheetah",
    "ant",
    "humanoid",
    "humanoidstandup",
    "inverted-pendulum",
    "inverted-double-pendulum",
    "reacher",
    "swimmer",
)


class MujocoTA:
    name, title, paper = "mujoco-ta", "Time-awareness on MuJoCo tasks", "Fig. 4, section 2.4"

    def tasks(self, ctx: Context) -> list[tuple[str, list[str]]]:
        """(preset, overrides) pairs; --quick: InvertedPendulum, 150k steps."""
        if ctx.quick:
            return [
                ("inverted-pendulum", ["steps=153600", "eval_every=10240"]),
                ("inverted-pendulum", ["steps=153600", "eval_every=10240", "gamma=1"]),
            ]
        return [(task, [f"gamma={gamma}"]) for task in FIG4_TASKS for gamma in (0.99, 1)]

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("hopper", 1)
        return [
            spec
            for preset, overrides in self.tasks(ctx)
            for spec in ctx.specs(preset, ["ta", "standard"], self.seeds, overrides)
        ]

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        groups: dict[tuple[str, float], list[RunSpec]] = {}
        for spec in specs:
            groups.setdefault((spec.preset, float(spec.config["gamma"])), []).append(spec)
        panels = list(groups)
        shipped = _shipped_curves() if ctx.quick else {}
        titles = [f"{p}, γ={g:g}" for p, g in panels] + [f"{name} (shipped)" for name in shipped]
        fig = make_subplots(1, len(titles), subplot_titles=titles)
        wins = []
        for column, key in enumerate(panels, start=1):
            finals = {}
            for agent, group in _by_agent(groups[key]).items():
                steps, mean, stderr = _mean_curve(ctx, group)
                _band(fig, steps, mean, stderr, agent, NAMES[agent], 1, column, column == 1)
                finals[agent] = float(np.mean(mean[-max(1, len(mean) // 5) :]))
            wins.append((key, finals["ta"], finals["standard"]))
        for column, runs in enumerate(shipped.values(), start=len(panels) + 1):
            for run in runs:
                steps = np.array([p["step"] for p in run["curve"]])
                values = np.array([p["return"] for p in run["curve"]], dtype=float)
                _band(
                    fig,
                    steps,
                    values,
                    np.zeros_like(values),
                    run["agent"],
                    NAMES[run["agent"]],
                    1,
                    column,
                    False,
                )
        fig.update_layout(
            height=380, title="Evaluation return against training steps (mean ± s.e. over seeds)"
        )
        better = sum(ta >= standard for _, ta, standard in wins)
        measured = "; ".join(f"{p} γ={g:g}: TA {ta:.0f}, PPO {st:.0f}" for (p, g), ta, st in wins)
        claims = [
            ClaimResult(
                "time-awareness (TA) significantly improves the performance and "
                "stability of PPO, especially for a discount of 1",
                f"mean return over the last fifth of training: {measured}",
                bool(better >= len(wins) / 2),
            )
        ]
        notes = []
        if ctx.quick:
            notes.append(
                "--quick: InvertedPendulum only, 150k steps; the shipped Hopper "
                "curves (1 seed, 1M steps, static/) are drawn beside it."
            )
        return FigureResult(
            self.name, self.title, self.paper, f"PPO, seeds {self.seeds}", claims, [fig], notes
        )


def _shipped_curves() -> dict[str, list[dict[str, Any]]]:
    import json

    from tl_core.shipped import STATIC_DIR, load_manifest

    out = {}
    for entry in load_manifest()["artifacts"]:
        if entry["kind"] == "curves":
            out[entry["name"]] = json.loads((STATIC_DIR / entry["path"]).read_text())["runs"]
    return out


# -- Fig. 5: InvertedPendulum values ------------------------------------------------------------


class InvertedPendulumValues:
    name, title, paper = "inverted-pendulum", "InvertedPendulum values", "Fig. 5"

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("inverted-pendulum-values", 1)
        return ctx.specs("inverted-pendulum-values", ["ta", "standard"], self.seeds)

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        from tl_core.envs.factory import make_env

        config = specs[0].config
        limit, gamma = int(config["time_limit"]), float(config["gamma"])
        fig = go.Figure()
        steps = np.arange(limit)
        truth = (1 - gamma ** (limit - steps)) / (1 - gamma)
        fig.add_trace(
            go.Scatter(
                x=steps,
                y=truth,
                name="return left if balanced to the end",
                line={"color": "#888", "dash": "dash"},
            )
        )
        stats = {}
        for agent, group in _by_agent(specs).items():
            traces = []
            for spec in group:
                policy = ctx.policy(spec)
                env = make_env(config["env_id"], limit, agent == "ta")
                obs, _ = env.reset(seed=12345)
                values = []
                for _ in range(limit):
                    values.append(float(policy.value_of(obs[None])[0]))
                    obs, _, terminated, truncated, _ = env.step(policy.act(obs[None])[0])
                    if terminated or truncated:
                        break
                traces.append(values)
            length = min(len(v) for v in traces)
            mean = np.mean([v[:length] for v in traces], 0)
            fig.add_trace(
                go.Scatter(
                    x=steps[:length], y=mean, name=NAMES[agent], line={"color": COLORS[agent]}
                )
            )
            corr = float(np.corrcoef(mean, truth[:length])[0, 1]) if length > 2 else 0.0
            stats[agent] = (
                corr,
                float(mean[: length // 2].mean()),
                float(mean[-max(1, length // 10) :].mean()),
                length,
            )
        fig.update_layout(
            height=380,
            title="Value estimate V(s_t) along an evaluation episode",
            xaxis_title="time step t",
            yaxis_title="V(s_t)",
        )
        ta_corr, ta_early, ta_late, ta_len = stats["ta"]
        _, st_early, st_late, st_len = stats["standard"]
        claims = [
            ClaimResult(
                "time-awareness enables PPO to learn an accurate exponential or linear "
                "decay of the expected return with time",
                f"TA's V(s_t) correlates with the return left at r = {ta_corr:.2f}; "
                f"{ta_early:.1f} early, {ta_late:.1f} in the last tenth "
                f"({ta_len} steps)",
                bool(ta_corr > 0.9 and ta_late < 0.5 * ta_early),
            ),
            ClaimResult(
                "the time-unaware one only learns a constant estimate",
                f"standard's V(s_t): {st_early:.1f} early, {st_late:.1f} in the last "
                f"tenth ({st_len} steps)",
                bool(abs(st_late - st_early) < 0.25 * max(abs(st_early), 1.0)),
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, T={limit}, gamma={gamma}, seeds {self.seeds}",
            claims,
            [fig],
        )


# -- Fig. 2: the Hopper photo finish ------------------------------------------------------------


class PhotoFinish:
    name, title, paper = "photo-finish", "The Hopper photo finish", "Fig. 2, section 2.4"
    episodes = 10

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("hopper-photo-finish", 1)
        return ctx.specs("hopper-photo-finish", ["ta", "standard"], self.seeds)

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        import mujoco

        from tl_core.envs.factory import make_env

        config = specs[0].config
        limit = int(config["time_limit"])
        fig = make_subplots(
            1,
            2,
            subplot_titles=("average last pose (x-z)", "forward position in the last 60 steps"),
        )
        measured = {}
        for agent, group in _by_agent(specs).items():
            finals, speeds, poses = [], [], []
            for spec in group:
                policy = ctx.policy(spec)
                env = make_env(config["env_id"], limit, agent == "ta")
                for episode in range(self.episodes):
                    obs, _ = env.reset(seed=12345 + episode)
                    xs, terminated, truncated = [], False, False
                    while not (terminated or truncated):
                        obs, _, terminated, truncated, _ = env.step(policy.act(obs[None])[0])
                        xs.append(float(env.unwrapped.data.qpos[0]))
                    data = env.unwrapped.data
                    mujoco.mj_forward(env.unwrapped.model, data)
                    poses.append(data.xpos[1:, [0, 2]].copy())
                    finals.append(xs[-1])
                    tail = np.diff(xs[-10:]).mean() if len(xs) > 10 else 0.0
                    speeds.append((tail, np.diff(xs).mean() if len(xs) > 1 else 0.0, len(xs)))
                    if episode == 0:
                        fig.add_trace(
                            go.Scatter(
                                x=np.arange(len(xs))[-60:],
                                y=xs[-60:],
                                name=f"{NAMES[agent]} (episode 1)",
                                line={"color": COLORS[agent]},
                            ),
                            row=1,
                            col=2,
                        )
            pose = np.mean(poses, 0)
            fig.add_trace(
                go.Scatter(
                    x=pose[:, 0] - pose[0, 0],
                    y=pose[:, 1],
                    mode="lines+markers",
                    name=f"{NAMES[agent]}: last pose",
                    line={"color": COLORS[agent], "width": 5},
                ),
                row=1,
                col=1,
            )
            measured[agent] = {
                "final_x": float(np.mean(finals)),
                "tail_speed": float(np.mean([s[0] for s in speeds])),
                "mean_speed": float(np.mean([s[1] for s in speeds])),
                "length": float(np.mean([s[2] for s in speeds])),
                "height": float(pose[0, 1]),
            }
        fig.add_hline(y=0.7, line={"color": "red", "dash": "dot"}, row=1, col=1)
        fig.update_layout(height=380, title=f"Hopper, T={limit}")
        ta, standard = measured["ta"], measured["standard"]
        claims = [
            ClaimResult(
                "the time-aware agent learns to jump forward just before the time limit "
                "in order to maximize its forward distance",
                f"TA: final x {ta['final_x']:.2f} m, speed in the last 10 steps "
                f"{ta['tail_speed'] / 0.008:.2f} m/s against {ta['mean_speed'] / 0.008:.2f} "
                f"on average, torso at {ta['height']:.2f} m at the end, which comes at step "
                f"{ta['length']:.0f} of {limit} on average",
                bool(ta["tail_speed"] > 1.2 * ta["mean_speed"] and ta["length"] >= limit - 1),
            ),
            ClaimResult(
                "the time-unaware PPO agent does not learn this behavior",
                f"standard: final x {standard['final_x']:.2f} m, last-10-step speed "
                f"{standard['tail_speed'] / 0.008:.2f} m/s against "
                f"{standard['mean_speed'] / 0.008:.2f} on average",
                bool(
                    ta["final_x"] > standard["final_x"]
                    and standard["tail_speed"] <= 1.2 * standard["mean_speed"]
                ),
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, T={limit}, {self.episodes} evaluation episodes, seeds {self.seeds}",
            claims,
            [fig],
        )


# -- Fig. 6: PEB on Hopper, Walker2d and the cube pusher -----------------------------------------


class PEBControl:
    name, title, paper = "peb-control", "Partial-episode bootstrapping in control", "Fig. 6"

    def presets(self, ctx: Context) -> list[str]:
        return ["hopper-peb", "cube-pusher-peb"] + ([] if ctx.quick else ["walker-peb"])

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("hopper-peb", 1)
        return [
            spec
            for preset in self.presets(ctx)
            for spec in ctx.specs(preset, ["peb", "standard"], self.seeds)
        ]

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        from tl_core.evaluation import evaluate

        presets = self.presets(ctx)
        fig = make_subplots(1, len(presets), subplot_titles=presets)
        claims, notes = [], []
        for column, preset in enumerate(presets, start=1):
            group = [s for s in specs if s.preset == preset]
            config = group[0].config
            metric = config["metric"]
            results = {}
            for agent, runs in _by_agent(group).items():
                steps, mean, stderr = _mean_curve(
                    ctx, runs, "discounted_return" if metric == "discounted_return" else "return"
                )
                _band(fig, steps, mean, stderr, agent, NAMES[agent], 1, column, column == 1)
                limit = int(config["eval_time_limit"] or config["time_limit"])
                if ctx.quick and limit > 10_000:
                    limit = 10_000
                episodes = 1 if limit > 10_000 else 3
                evaluations = [
                    evaluate(
                        ctx.policy(s),
                        config["env_id"],
                        limit,
                        agent == "ta",
                        episodes,
                        12345,
                        float(config["gamma"]),
                    )
                    for s in runs
                ]
                results[agent] = {
                    key: float(np.mean([e[key] for e in evaluations]))
                    for key in ("discounted_return", "length", "return")
                }
                results[agent]["limit"] = limit
            peb, standard = results["peb"], results["standard"]
            if preset == "cube-pusher-peb":
                claims.append(
                    ClaimResult(
                        "on the Infinite Cube Pusher our agent drastically outperforms the "
                        "standard PPO",
                        f"targets per {peb['limit']} steps: PEB {peb['return']:.1f}, "
                        f"standard {standard['return']:.1f}",
                        bool(peb["return"] > standard["return"]),
                    )
                )
            else:
                claims.append(
                    ClaimResult(
                        f"{preset}: partial-episode bootstrapping allows our agent to "
                        "significantly outperform the standard PPO",
                        f"discounted return: PEB {peb['discounted_return']:.1f}, standard "
                        f"{standard['discounted_return']:.1f}; survival: PEB {peb['length']:.0f}, "
                        f"standard {standard['length']:.0f} of {peb['limit']} steps",
                        bool(peb["discounted_return"] > standard["discounted_return"]),
                    )
                )
            if preset == "hopper-peb":
                claims.append(
                    ClaimResult(
                        "even if trained with episodes of only 200 steps, the agent with PEB "
                        "manages to learn to hop for at least 10^6 time steps",
                        f"the PEB hopper hopped {peb['length']:.0f} of {peb['limit']} steps",
                        bool(peb["length"] >= peb["limit"]),
                    )
                )
        if ctx.quick:
            notes.append("--quick: survival evaluated up to 10^4 steps, not 10^6; no Walker2d.")
        fig.update_layout(
            height=380, title="Evaluation (discounted return, or targets) against training steps"
        )
        return FigureResult(
            self.name, self.title, self.paper, f"PPO, seeds {self.seeds}", claims, [fig], notes
        )


# -- Fig. 7: experience replay ------------------------------------------------------------------


class Replay:
    name, title, paper = "replay", "Timeouts and experience replay", "Fig. 7, section 3.4"

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("difficult-gridworld-replay", 10)
        _, sweep = resolve(get_preset("difficult-gridworld-replay"), [])
        self.sizes = sweep[1]
        return [
            spec
            for size in self.sizes
            for spec in ctx.specs(
                "difficult-gridworld-replay",
                ["standard", "peb"],
                self.seeds,
                [f"replay_capacity={size}"],
            )
        ]

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        fig = make_subplots(1, 2, subplot_titles=("without PEB", "with PEB"), shared_yaxes=True)
        palette = ["#440154", "#3b528b", "#21918c", "#5ec962"]
        areas: dict[str, dict[int, float]] = {"standard": {}, "peb": {}}
        for column, agent in enumerate(("standard", "peb"), start=1):
            for color, size in zip(palette, self.sizes, strict=False):
                group = [
                    s for s in specs if s.agent == agent and s.config["replay_capacity"] == size
                ]
                steps, mean, _ = _mean_curve(ctx, group)
                fig.add_trace(
                    go.Scatter(
                        x=steps,
                        y=mean,
                        name=f"buffer {size:,}",
                        line={"color": color},
                        showlegend=column == 1,
                    ),
                    row=1,
                    col=column,
                )
                areas[agent][size] = float(mean.mean())
        fig.update_layout(
            height=380,
            title="Greedy policy's return (exact) against training steps, mean over seeds",
        )
        std, peb = areas["standard"], areas["peb"]
        smallest, largest = min(self.sizes), max(self.sizes)
        claims = [
            ClaimResult(
                "when timeout terminations are not properly considered, experience "
                "replay significantly hurts the performance",
                "mean return over training without PEB: "
                + ", ".join(f"buffer {s:,}: {v:.0f}" for s, v in std.items()),
                bool(std[smallest] - std[largest] > 50),
            ),
            ClaimResult(
                "by continuing to bootstrap whenever a timeout termination is "
                "encountered, varying the buffer size has almost no effect",
                "with PEB: " + ", ".join(f"buffer {s:,}: {v:.0f}" for s, v in peb.items()),
                bool(max(peb.values()) - min(peb.values()) < 25),
            ),
        ]
        config = specs[0].config
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"tabular Q-learning with replay, T={config['time_limit']}, "
            f"{config['steps']} steps, {len(self.seeds)} seeds",
            claims,
            [fig],
        )


FIGURES = {
    figure.name: figure
    for figure in (
        TwoGoal,
        LastMoment,
        QueueOfCars,
        MujocoTA,
        InvertedPendulumValues,
        PhotoFinish,
        PEBControl,
        Replay,
    )
}

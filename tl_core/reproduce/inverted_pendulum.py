"""Fig. 4, InvertedPendulum values: the value estimate V(s_t) of time-aware and standard PPO
along an evaluation episode, beside the return left if the pole is balanced to the end."""

from __future__ import annotations

from typing import Any

import numpy as np
import plotly.graph_objects as go

from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, by_agent
from tl_core.reproduce.plotting import COLORS, NAMES
from tl_core.runs.spec import RunSpec


class InvertedPendulumValues:
    name, title, paper = "inverted-pendulum", "InvertedPendulum values", "Fig. 4"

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
        for agent, group in by_agent(specs).items():
            traces = [
                _values_along_episode(
                    ctx.policy(spec), make_env(config["env_id"], limit, agent == "ta"), limit
                )
                for spec in group
            ]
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


def _values_along_episode(policy: Any, env: Any, limit: int) -> list[float]:
    """The policy's V(s_t) at each step of one episode (reset with seed 12345) that it plays."""
    obs, _ = env.reset(seed=12345)
    values = []
    for _ in range(limit):
        values.append(float(policy.value_of(obs[None])[0]))
        obs, _, terminated, truncated, _ = env.step(policy.act(obs[None])[0])
        if terminated or truncated:
            break
    return values

"""Fig. 4, InvertedPendulum values: the value estimate V(s_t) of time-aware and standard PPO
along an evaluation episode, beside the return left if the pole is balanced to the end."""

from __future__ import annotations

from typing import Any

import numpy as np
import plotly.graph_objects as go

from tl_core.analysis.verdicts import beyond
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, by_agent
from tl_core.reproduce.plotting import COLORS, NAMES
from tl_core.runs.spec import RunSpec


class InvertedPendulumValues:
    name, title, paper = "inverted-pendulum", "InvertedPendulum values", "Fig. 4"

    def needs(self, ctx: Context) -> list[RunSpec]:
        if not ctx.quick:
            return ctx.campaign_specs("fig4-inverted-pendulum")
        return ctx.specs(
            "inverted-pendulum-values",
            ["ta", "standard"],
            ctx.seeds_for("inverted-pendulum-values", 1),
        )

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
        stats: dict[str, dict[str, list[float]]] = {}
        for agent, group in by_agent(specs).items():
            group.sort(key=lambda spec: spec.seed)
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
            stats[agent] = {
                "r": [_correlation(np.array(v), truth[: len(v)]) for v in traces],
                "drift": [_relative_drift(np.array(v)) for v in traces],
                "length": [float(len(v)) for v in traces],
            }
        fig.update_layout(
            height=380,
            title="Value estimate V(s_t) along an evaluation episode",
            xaxis_title="time step t",
            yaxis_title="V(s_t)",
        )
        seeds = sorted({spec.seed for spec in specs})
        ta, standard = stats["ta"], stats["standard"]
        decays = beyond(ta["r"], ACCURATE, above=True)
        constant = beyond(standard["drift"], CONSTANT, above=False)
        claims = [
            ClaimResult(
                "Fig. 4",
                "time-awareness enables PPO to learn an accurate exponential or linear "
                "decay of the expected return with time",
                f"per seed, the correlation of TA's V(s_t) along an episode with the return "
                f"left if balanced to the end; holds when over {ACCURATE} by 2 s.e.",
                f"TA's values follow the return left (mean episode length "
                f"{np.mean(ta['length']):.0f} of {limit})",
                decays.verdict,
                seeds,
                {"r": ta["r"], "episode length": ta["length"]},
                decays.mean,
                decays.se,
            ),
            ClaimResult(
                "Fig. 4",
                "the time-unaware one only learns a constant estimate",
                "per seed, how far standard's V(s_t) moves between the first half and the last "
                f"tenth of an episode, relative to the first half; holds when under {CONSTANT} "
                "by 2 s.e.",
                f"standard's V(s_t) moves by {np.mean(standard['drift']):.0%} (mean over seeds)",
                constant.verdict,
                seeds,
                {"relative drift": standard["drift"], "episode length": standard["length"]},
                constant.mean,
                constant.se,
            ),
        ]
        return FigureResult(
            self.name,
            self.title,
            self.paper,
            f"PPO, T={limit}, gamma={gamma}, {config['steps']:,} steps, seeds {seeds}",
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


ACCURATE = 0.9  # correlation with the return left that counts as an accurate decay
CONSTANT = 0.25  # relative change along an episode that still counts as constant


def _correlation(values: np.ndarray, truth: np.ndarray) -> float:
    if len(values) < 3 or np.std(values) == 0:
        return 0.0
    return float(np.corrcoef(values, truth)[0, 1])


def _relative_drift(values: np.ndarray) -> float:
    """|mean of the last tenth - mean of the first half| / max(|first half|, 1)."""
    early = float(values[: max(1, len(values) // 2)].mean())
    late = float(values[-max(1, len(values) // 10) :].mean())
    return abs(late - early) / max(abs(early), 1.0)

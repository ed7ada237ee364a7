"""Fig. 3 (section 2.4), time-awareness on MuJoCo tasks: the learning curves of time-aware and
standard PPO at discounts 0.99 and 1, and whether time-awareness does better."""

from __future__ import annotations

from typing import Any

import numpy as np
from plotly.subplots import make_subplots

from tl_core.reproduce.figure import ClaimResult, Context, FigureResult
from tl_core.reproduce.plotting import NAMES, agent_bands, band
from tl_core.runs.spec import RunSpec

FIG3_TASKS = (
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
    name, title, paper = "mujoco-ta", "Time-awareness on MuJoCo tasks", "Fig. 3, section 2.4"

    def tasks(self, ctx: Context) -> list[tuple[str, list[str]]]:
        """(preset, overrides) pairs; --quick: InvertedPendulum, 150k steps."""
        if ctx.quick:
            return [
                ("inverted-pendulum", ["steps=153600", "eval_every=10240"]),
                ("inverted-pendulum", ["steps=153600", "eval_every=10240", "gamma=1"]),
            ]
        return [(task, [f"gamma={gamma}"]) for task in FIG3_TASKS for gamma in (0.99, 1)]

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
            means = agent_bands(fig, ctx, groups[key], column)
            wins.append((key, _last_fifth(means["ta"]), _last_fifth(means["standard"])))
        for column, runs in enumerate(shipped.values(), start=len(panels) + 1):
            for run in runs:
                steps = np.array([p["step"] for p in run["curve"]])
                values = np.array([p["return"] for p in run["curve"]], dtype=float)
                band(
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


def _last_fifth(mean: np.ndarray) -> float:
    """The mean of a curve over its last fifth (at least its last point)."""
    return float(np.mean(mean[-max(1, len(mean) // 5) :]))


def _shipped_curves() -> dict[str, list[dict[str, Any]]]:
    """The learning curves shipped in static/, by artifact name."""
    import json

    from tl_core.shipped import STATIC_DIR, load_manifest

    out = {}
    for entry in load_manifest()["artifacts"]:
        if entry["kind"] == "curves":
            out[entry["name"]] = json.loads((STATIC_DIR / entry["path"]).read_text())["runs"]
    return out

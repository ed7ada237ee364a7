"""Fig. 7 (section 3.4), timeouts and experience replay: Q-learning with replay buffers of
several sizes on the Difficult Gridworld, with and without partial-episode bootstrapping."""

from __future__ import annotations

import numpy as np
from plotly.subplots import make_subplots

from tl_core.analysis.verdicts import compare, equivalent
from tl_core.presets import get_preset, resolve
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, mean_curve
from tl_core.reproduce.plotting import panel_line
from tl_core.runs.spec import RunSpec

# "almost no effect": buffer sizes whose mean returns over training differ by less than this
# (the return of a step is -1, so: fewer than 25 steps a greedy episode)
NO_EFFECT = 25.0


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
        areas: dict[str, dict[int, list[float]]] = {"standard": {}, "peb": {}}
        for column, agent in enumerate(("standard", "peb"), start=1):
            for color, size in zip(palette, self.sizes, strict=False):
                group = [
                    s for s in specs if s.agent == agent and s.config["replay_capacity"] == size
                ]
                group.sort(key=lambda s: s.seed)
                steps, mean, _ = mean_curve(ctx, group)
                panel_line(fig, steps, mean, f"buffer {size:,}", color, column)
                areas[agent][size] = [
                    float(np.mean([p["return"] for p in ctx.curve(s)])) for s in group
                ]
        fig.update_layout(
            height=380,
            title="Greedy policy's return (exact) against training steps, mean over seeds",
        )
        smallest, largest = min(self.sizes), max(self.sizes)
        std, peb = areas["standard"], areas["peb"]
        hurts = compare(std[smallest], std[largest])
        no_effect = equivalent(peb[smallest], peb[largest], NO_EFFECT)

        def means(by_size: dict[int, list[float]]) -> str:
            return ", ".join(f"buffer {s:,}: {np.mean(v):.0f}" for s, v in by_size.items())

        seeds = sorted(self.seeds)
        claims = [
            ClaimResult(
                "Fig. 7",
                "when timeout terminations are not properly considered, experience "
                "replay significantly hurts the performance",
                f"per seed, the mean return over training without PEB: buffer {smallest:,} "
                f"minus buffer {largest:,}; holds when over 2 s.e. above 0",
                f"without PEB: {means(std)}",
                hurts.verdict,
                seeds,
                {f"buffer {smallest:,}": std[smallest], f"buffer {largest:,}": std[largest]},
                hurts.difference,
                hurts.se,
            ),
            ClaimResult(
                "Fig. 7",
                "by continuing to bootstrap whenever a timeout termination is "
                "encountered, varying the buffer size has almost no effect",
                f"the same difference with PEB; holds when it is within ±{NO_EFFECT:g} by 2 "
                f"s.e., fails when it is outside by 2 s.e.",
                f"with PEB: {means(peb)}",
                no_effect.verdict,
                seeds,
                {f"buffer {smallest:,}": peb[smallest], f"buffer {largest:,}": peb[largest]},
                no_effect.difference,
                no_effect.se,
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

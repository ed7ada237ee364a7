"""Fig. 7 (section 3.4), timeouts and experience replay: Q-learning with replay buffers of
several sizes on the Difficult Gridworld, with and without partial-episode bootstrapping."""

from __future__ import annotations

from plotly.subplots import make_subplots

from tl_core.presets import get_preset, resolve
from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, mean_curve
from tl_core.reproduce.plotting import panel_line
from tl_core.runs.spec import RunSpec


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
                steps, mean, _ = mean_curve(ctx, group)
                panel_line(fig, steps, mean, f"buffer {size:,}", color, column)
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

"""Fig. 5 (section 2.4), the Hopper photo finish: the last pose and the last steps of
time-aware and standard PPO, and whether only the time-aware hopper jumps at the time limit."""

from __future__ import annotations

from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from tl_core.reproduce.figure import ClaimResult, Context, FigureResult, by_agent
from tl_core.reproduce.plotting import COLORS, NAMES
from tl_core.runs.spec import RunSpec


class PhotoFinish:
    name, title, paper = "photo-finish", "The Hopper photo finish", "Fig. 5, section 2.4"
    episodes = 10

    def needs(self, ctx: Context) -> list[RunSpec]:
        self.seeds = ctx.seeds_for("hopper-photo-finish", 1)
        return ctx.specs("hopper-photo-finish", ["ta", "standard"], self.seeds)

    def build(self, ctx: Context, specs: list[RunSpec]) -> FigureResult:
        from tl_core.envs.factory import make_env

        config = specs[0].config
        limit = int(config["time_limit"])
        fig = make_subplots(
            1,
            2,
            subplot_titles=("average last pose (x-z)", "forward position in the last 60 steps"),
        )
        measured = {}
        for agent, group in by_agent(specs).items():
            finals, speeds, poses = [], [], []
            for spec in group:
                policy = ctx.policy(spec)
                env = make_env(config["env_id"], limit, agent == "ta")
                for episode in range(self.episodes):
                    xs, last_pose = _play_to_the_end(policy, env, 12345 + episode)
                    poses.append(last_pose)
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


def _play_to_the_end(policy: Any, env: Any, seed: int) -> tuple[list[float], np.ndarray]:
    """One episode: the hopper's forward position after each step, and its last pose (the
    (x, z) of each body but the world)."""
    import mujoco

    obs, _ = env.reset(seed=seed)
    xs, terminated, truncated = [], False, False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = env.step(policy.act(obs[None])[0])
        xs.append(float(env.unwrapped.data.qpos[0]))
    data = env.unwrapped.data
    mujoco.mj_forward(env.unwrapped.model, data)
    return xs, data.xpos[1:, [0, 2]].copy()

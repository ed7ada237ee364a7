"""`tl demo`: both ideas of the paper in the terminal, in a few seconds."""

from __future__ import annotations

from tl_core.cli.format import format_grid
from tl_core.presets import get_preset, resolve
from tl_core.solve import solve
from tl_core.time_limits import Switches
from tl_core.train_tabular import train_tabular


def run_demo() -> None:
    print("The Last Moment problem (T=2): the best time-unaware policy is a coin flip.")
    unaware = solve("tl/LastMoment-v0", time_limit=2, objective="time-unaware")
    print(
        f"  P(jump) = {unaware['p_jump_by_remaining']['1']}, return {unaware['metrics']['return']}"
    )
    aware = solve("tl/LastMoment-v0", time_limit=2, objective="time-limited")
    print(f"  a time-aware agent jumps by remaining time: {aware['p_jump_by_remaining']}")
    print()
    preset = get_preset("two-goal-gridworld")
    config, _ = resolve(preset, [])
    for agent in ("standard", "ta", "peb"):
        result = train_tabular(Switches.parse(agent).apply(config), preset.seeds)
        seconds = result["metrics"]["seconds"]
        print(f"Two-Goal Gridworld, {agent} Q-learning, 10 seeds ({seconds:.1f} s):")
        print(format_grid(result["values"], result["policy"]))
        print()
    print("Standard: values leak from out-of-reach cells (49 and 19 beside the goals).")
    print("TA (shown at the full T=3): stays put where no goal can be reached in time.")
    print("PEB: heads for the 50 goal from everywhere, as if there were no time limit.")

"""Readable text for `tl` results (what prints without --json)."""

from __future__ import annotations

from typing import Any

ARROWS = {"up": "^", "down": "v", "left": "<", "right": ">", "stay": "o", None: " "}


def format_grid(values: list[list[Any]], policy: list[list[Any]] | None) -> str:
    lines = []
    for r, row in enumerate(values):
        cells = []
        for c, value in enumerate(row):
            if value is None:
                cells.append("   ####")
                continue
            arrow = ARROWS.get(policy[r][c], "?") if policy else ""
            cells.append(f"{value:6.1f}{arrow}")
        lines.append(" ".join(cells))
    return "\n".join(lines)


def format_result(result: dict[str, Any]) -> str:
    title = result.get("preset") or result["env"]
    kind = result.get("agent") or result.get("objective")
    config = result["config"]
    lines = [f"{title} ({kind}), T={config['time_limit']}, gamma={config['gamma']}"]
    if "seeds" in result:
        lines[0] += f", seeds={result['seeds']}"
    if "values_by_remaining" in result:
        for tau in sorted(result["values_by_remaining"], key=int, reverse=True):
            lines.append(f"remaining time {tau}:")
            lines.append(
                format_grid(result["values_by_remaining"][tau], result["policy_by_remaining"][tau])
            )
    elif (
        isinstance(result.get("values"), list)
        and result["values"]
        and isinstance(result["values"][0], list)
    ):
        lines.append(format_grid(result["values"], result.get("policy")))
    if "p_jump_by_remaining" in result:
        p = result["p_jump_by_remaining"]
        lines.append("P(jump) by remaining time: " + ", ".join(f"{k}: {v:g}" for k, v in p.items()))
    metrics = result.get("metrics", {})
    if "return" in metrics:
        lines.append(f"expected return of the policy: {metrics['return']:.4f}")
    return "\n".join(lines)


def format_sweep(result: dict[str, Any]) -> str:
    lines = [f"{result['preset']} ({result['agent']}), seeds={result['seeds']}"]
    for value, metrics in result["metrics"].items():
        curve = result["curves"][value]["return"]
        lines.append(
            f"{result['sweep']}={value}: final return {metrics['return']:.1f}, "
            f"mean over training {sum(curve) / len(curve):.1f}"
        )
    return "\n".join(lines)


def format_ppo(result: dict[str, Any]) -> str:
    config = result["config"]
    lines = [
        f"{result['preset']} ({result['agent']}): {config['env_id']}, T={config['time_limit']}, "
        f"gamma={config['gamma']}, {config['steps']} steps, seeds={result['seeds']}"
    ]
    for run in result["runs"]:
        m = run["metrics"]
        lines.append(
            f"  seed {run['seed']}: return {m['return']:.2f}, "
            f"discounted {m['discounted_return']:.2f}, "
            f"length {m['length']:.0f} (T={m['eval_time_limit']}), {m['steps_per_second']} steps/s"
        )
        if run.get("checkpoint"):
            lines.append(f"    checkpoint: {run['checkpoint']}")
    metrics = result["metrics"]
    lines.append(f"mean {metrics['metric']}: {metrics['score']:.3f}")
    return "\n".join(lines)


def format_eval(result: dict[str, Any]) -> str:
    m = result["metrics"]
    lines = [
        f"{result['env']} ({result['agent']}, seed {result['seed']}), {len(m['episodes'])} "
        f"episodes of at most {m['time_limit']} steps:",
        f"  return {m['return']:.2f} +- {m['return_std']:.2f}, "
        f"discounted {m['discounted_return']:.2f}, "
        f"length {m['length']:.1f}",
    ]
    if "targets" in m:
        lines.append(f"  targets reached per episode: {m['targets']:.2f}")
    if "final_x" in m:
        lines.append(f"  final forward position: {m['final_x']:.3f}")
    return "\n".join(lines)

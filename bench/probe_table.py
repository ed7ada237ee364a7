"""The table of probe results the dashboard ships: each target probed with its default steps.

Writes static/probes/results.json, a list of `ProbeResult.to_json()` dicts (with the probe
code's version and when each was measured). `--only` probes some rows and merges them into
the file, replacing the rows of the same target and settings; all rows take about 20
CPU-minutes.

    python bench/probe_table.py [--only tl:q-standard sb3:DQN-no-timeout ...]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from tl_core.cli.probe import stored_form
from tl_core.probe.run import probe
from tl_core.shipped import STATIC_DIR

RESULTS = STATIC_DIR / "probes" / "results.json"
ROOT = Path(__file__).resolve().parents[1]
NO_TIMEOUT = {"replay_buffer_kwargs": {"handle_timeout_termination": False}}

# row name -> (target, settings, steps or None for the target's default)
ROWS: dict[str, tuple[str, dict[str, Any], int | None]] = {
    **{name: (name, {}, None) for name in ("tl:q-standard", "tl:q-ta", "tl:q-peb")},
    **{name: (name, {}, None) for name in ("tl:standard", "tl:ta", "tl:peb")},
    **{name: (name, {}, None) for name in ("sb3:PPO", "sb3:A2C", "sb3:DQN")},
    "sb3:DQN-no-timeout": ("sb3:DQN", NO_TIMEOUT, None),
    "examples.cleanrl_ppo:make_buggy": ("examples.cleanrl_ppo:make_buggy", {}, 3000),
    "examples.cleanrl_ppo:make_fixed": ("examples.cleanrl_ppo:make_fixed", {}, 3000),
}


def identity(result: dict[str, Any]) -> str:
    return json.dumps([result["target"], result["settings"]], sort_keys=True, default=str)


def merge(old: list[dict[str, Any]], new: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """`old` with `new` in place of the rows of the same target and settings, in ROWS order."""
    merged = {identity(row): row for row in old}
    merged.update({identity(row): row for row in new})
    order = [row[0] for row in ROWS.values()]
    return sorted(
        merged.values(),
        key=lambda r: order.index(r["target"]) if r["target"] in order else len(order),
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=list(ROWS), metavar="ROW")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()
    os.chdir(ROOT)  # the examples' module:function targets import from the checkout
    sys.path.insert(0, str(ROOT))
    measured = []
    for name in args.only or ROWS:
        target, settings, steps = ROWS[name]
        print(f"probing {name} ...", file=sys.stderr, flush=True)
        result = probe(target, settings, steps)
        print(result.to_text(), file=sys.stderr, flush=True)
        measured.append(stored_form(result.to_json(), settings))
    old = json.loads(args.output.read_text()) if args.output.exists() else []
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(merge(old, measured), indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

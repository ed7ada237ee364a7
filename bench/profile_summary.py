"""Where a sampled process spends its time: py-spy's raw stacks, summed per function.

    python bench/profile_summary.py PROFILE.txt [--top 25]

A raw profile holds one line per distinct stack, `frame;frame;...;frame COUNT`, outermost
first, each frame `function (file:line)`. A function's *self* share is the samples in which
it is the innermost frame; its *inclusive* share, the samples in which it is anywhere on the
stack (once per stack, however deep the recursion).
"""

from __future__ import annotations

import argparse
import re
from collections import Counter
from pathlib import Path

FRAME = re.compile(r"^(?P<function>.*?) \((?P<file>[^()]*?)(?::\d+)?\)$")


def function_of(frame: str) -> str:
    """`function (file)`, the line number dropped: one entry per function."""
    match = FRAME.match(frame.strip())
    if match is None:
        return frame.strip()
    return f"{match['function']} ({match['file']})"


def read_stacks(path: Path) -> list[tuple[list[str], int]]:
    stacks = []
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if stack and count.isdigit():
            stacks.append(([function_of(f) for f in stack.split(";")], int(count)))
    return stacks


def top_functions(path: Path, top: int = 25) -> dict:
    """The total samples and the `top` functions by self and by inclusive share (percent)."""
    if not path.exists():
        return {"samples": 0, "self": [], "inclusive": []}
    stacks = read_stacks(path)
    total = sum(count for _, count in stacks)
    own: Counter[str] = Counter()
    anywhere: Counter[str] = Counter()
    for frames, count in stacks:
        own[frames[-1]] += count
        for function in set(frames):
            anywhere[function] += count

    def shares(counter: Counter[str]) -> list[tuple[str, float]]:
        return [(name, round(100 * n / total, 1)) for name, n in counter.most_common(top)]

    return {"samples": total, "self": shares(own), "inclusive": shares(anywhere)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("profile", type=Path)
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args()
    if not args.profile.is_file():
        parser.error(f"no profile at {args.profile}")
    summary = top_functions(args.profile, args.top)
    print(f"{summary['samples']} samples")
    for kind in ("self", "inclusive"):
        print(f"\n{kind}:")
        for name, share in summary[kind]:
            print(f"{share:6.1f}%  {name}")


if __name__ == "__main__":
    main()

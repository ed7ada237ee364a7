"""The assignments' autograder: `python -m lessons.assignments.grade ASSIGNMENT`, from the
repository's root.

It trains the learner on `tl probe`'s probe environments (`tl_core.probe.run.probe`) with the
assignment's fixed budget and seeds, and checks each value it learned against the exact value
that a learner with partial-episode bootstrapping converges to (`tl_core/probe/answers.py`,
from dynamic programming). A check passes when the seeds agree, the values have settled, and
they lie within the probe's tolerance of that exact value. It prints a line per check and
exits with 0 only when every check passes (1 otherwise, 2 for a target it cannot load).

    python -m lessons.assignments.grade peb_dqn                # the starter you edit
    python -m lessons.assignments.grade peb_dqn --target my_dqn:make_agent
    python -m lessons.assignments.grade peb_dqn --solution     # the teacher's solution
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from tl_core.probe import answers as a
from tl_core.probe.probes import DEFAULT_SEEDS
from tl_core.probe.result import ProbeResult
from tl_core.probe.run import probe
from tl_core.probe.settings import ProbeError


@dataclass(frozen=True)
class Assignment:
    name: str
    title: str
    starter: str  # the factory the student edits, module:function
    solution: str
    probes: tuple[str, ...]
    steps: int  # per probe run and seed
    seeds: tuple[int, ...] = DEFAULT_SEEDS


ASSIGNMENTS = {
    assignment.name: assignment
    for assignment in (
        Assignment(
            "peb_dqn",
            "add partial-episode bootstrapping to a small DQN",
            "lessons.assignments.peb_dqn.dqn:make_agent",
            "lessons.assignments.solutions.peb_dqn:make_agent",
            ("constant", "last-state", "terminal-at-limit", "calibration"),
            steps=500,
        ),
        Assignment(
            "reset_obs_ppo",
            "find the reset-observation bug in a PPO loop",
            "lessons.assignments.reset_obs_ppo.ppo:make_agent",
            "lessons.assignments.solutions.reset_obs_ppo:make_agent",
            ("constant", "last-state", "terminal-at-limit"),
            steps=1000,
        ),
    )
}

# What a learner that bootstraps at truncations, from the final observation, and never at a
# termination gives on each probe: the treatment whose exact values it is checked against.
EXPECTED = {
    "constant": a.BOOTSTRAPS,
    "last-state": a.BOOTSTRAPS,
    "terminal-at-limit": a.STOPS_WHEN_BOTH,
    "calibration": a.STOPS_AT_TERMINATIONS,
}
POINTS = ("first_step", "last_step")


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    learned: str
    exact: str
    note: str = ""

    def line(self) -> str:
        mark = "PASS" if self.passed else "FAIL"
        line = f"{mark}  {self.name:<22} learned {self.learned:<15} exact {self.exact}"
        return f"{line}; {self.note}" if self.note else line


@dataclass(frozen=True)
class Grade:
    assignment: Assignment
    target: str
    result: ProbeResult
    checks: tuple[Check, ...]

    @property
    def passed(self) -> bool:
        return all(check.passed for check in self.checks)

    def report(self) -> str:
        seeds = ", ".join(str(seed) for seed in self.result.seeds)
        lines = [
            f"{self.assignment.name}: {self.assignment.title}",
            f"target {self.target}: {self.result.steps:,} steps per probe and seed, seeds "
            f"{seeds}, {self.result.seconds:.0f} s",
            "values at an episode's first step, then at its last step before the limit",
            *(check.line() for check in self.checks),
            f"{sum(c.passed for c in self.checks)} of {len(self.checks)} checks pass: "
            + ("PASSED" if self.passed else "FAILED"),
        ]
        return "\n".join(lines)


def shown(value: float | list[float] | None) -> str:
    if value is None:
        return "-"
    if isinstance(value, list) and f"{value[0]:.3f}" != f"{value[1]:.3f}":
        return f"{value[0]:.3f}-{value[1]:.3f}"  # a band over the learner's lambda
    return f"{value[0] if isinstance(value, list) else value:.3f}"


def run_check(run_name: str, run: dict) -> Check:
    """Whether the values learned on one probe run are the expected treatment's."""
    expected = EXPECTED[run_name.split(" ")[0]]
    exact = run["exact"][expected]
    points = [p for p in POINTS if p in run["measured"]]
    learned = " then ".join(f"{run['measured'][p]['mean']:.3f}" for p in points)
    wanted = " then ".join(shown(exact[p]) for p in points) + f" ({expected})"
    found = "it matches: " + (", ".join(run["matches"]) or "no treatment")
    if not run["converged"]:
        return Check(run_name, False, learned, wanted, f"{run['not_converged_because']}; {found}")
    if expected in run["matches"]:
        return Check(run_name, True, learned, wanted)
    return Check(run_name, False, learned, wanted, found)


def verdict_check(result: ProbeResult) -> Check:
    """tl probe's verdict, from the constant probe under both limits: bootstraps at
    truncations, without reading the remaining time."""
    passed = result.bootstraps_at_truncation is True and result.time_aware is False
    short, long = (result.evidence[f"constant T={limit}"] for limit in (5, 25))
    learned = " and ".join(f"{run['measured']['first_step']['mean']:.3f}" for run in (short, long))
    exact = shown(short["exact"][a.BOOTSTRAPS]["first_step"]) + " under both limits"
    return Check("verdict", passed, learned, exact, "" if passed else result.verdict)


def grade(assignment: Assignment, target: str | None = None) -> Grade:
    target = target or assignment.starter
    result = probe(
        target,
        steps=assignment.steps,
        seeds=assignment.seeds,
        probes=assignment.probes,
        on_run=lambda name: print(f"  training on the {name} probe ...", file=sys.stderr),
    )
    checks = [run_check(name, run) for name, run in result.evidence.items()]
    return Grade(assignment, target, result, (*checks, verdict_check(result)))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m lessons.assignments.grade", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("assignment", choices=sorted(ASSIGNMENTS))
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--target", help="grade this factory instead, module:function")
    which.add_argument("--solution", action="store_true", help="grade the teacher's solution")
    args = parser.parse_args(argv)
    assignment = ASSIGNMENTS[args.assignment]
    target = assignment.solution if args.solution else args.target
    try:
        result = grade(assignment, target)
    except ProbeError as error:
        print(f"grade: {error}", file=sys.stderr)
        return 2
    print(result.report())
    return 0 if result.passed else 1


if __name__ == "__main__":
    sys.exit(main())

"""What `tl probe` reports: the verdict, its evidence, and the JSON of `--json`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class ProbeResult:
    target: str
    bootstraps_at_truncation: bool | None  # None: not converged, or matches no treatment
    time_aware: bool | None
    verdict: str
    evidence: dict[str, dict[str, Any]]  # per probe run
    settings: dict[str, Any]
    steps: int
    seeds: list[int]
    checks: dict[str, str] = field(default_factory=dict)
    calibration: dict[str, Any] | None = None
    seconds: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "target": self.target,
            "bootstraps_at_truncation": self.bootstraps_at_truncation,
            "time_aware": self.time_aware,
            "verdict": self.verdict,
            "evidence": self.evidence,
            "checks": self.checks,
            "calibration": self.calibration,
            "settings": self.settings,
            "steps": self.steps,
            "seeds": self.seeds,
            "seconds": round(self.seconds, 3),
        }

    def to_text(self) -> str:
        lines = [
            f"{self.target}: {self.verdict}",
            f"  bootstraps at truncation: {_yes_no(self.bootstraps_at_truncation)}   "
            f"time-aware: {_yes_no(self.time_aware)}   "
            f"({self.steps:,} steps x {len(self.seeds)} seeds, {self.seconds:.1f} s)",
        ]
        for name, run in self.evidence.items():
            if "skipped" in run:
                lines.append(f"  {name:<22} skipped: {run['skipped']}")
                continue
            measured = "  ".join(
                f"{point.removesuffix('_step')} {value['mean']:.3f}"
                for point, value in run["measured"].items()
            )
            matches = ", ".join(run["matches"]) or "no treatment"
            settled = "" if run["converged"] else "  NOT CONVERGED"
            lines.append(f"  {name:<22} {measured:<26} matches: {matches}{settled}")
            for treatment, exact in run["exact"].items():
                shown = "  ".join(
                    f"{point.removesuffix('_step')} {_value(value)}"
                    for point, value in exact.items()
                    if value is not None
                )
                lines.append(f"    {treatment:<46} {shown}")
        for probe, sentence in self.checks.items():
            lines.append(f"  check {probe}: {sentence}")
        return "\n".join(lines)


def _yes_no(value: bool | None) -> str:
    return {True: "yes", False: "no", None: "undetermined"}[value]


def _value(value) -> str:
    if isinstance(value, list):
        return f"{value[0]:.3f}-{value[1]:.3f}"
    return f"{value:.3f}"

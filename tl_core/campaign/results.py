"""The campaign's committed results, read back: each run's metrics, curve, policy and
evaluation record, found by its run key.

`tl reproduce` draws the paper's PPO figures from these files alone (no training), and
`tl static verify` re-measures their shipped numbers. A run key names one config and seed,
so a result made by other code or settings is not found here: its figure says it is missing.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tl_core.shipped import STATIC_DIR

if TYPE_CHECKING:
    from tl_core.agents.policy import NumpyActorCritic

CAMPAIGN_DIR = STATIC_DIR / "campaign"


@dataclass(frozen=True)
class CampaignRun:
    """One finished run of the campaign, as written to `<experiment>/<variant>.json`."""

    entry: dict[str, Any]
    folder: Path  # the campaign's folder: `policy` paths are relative to it
    experiment: str
    variant: str

    @property
    def seed(self) -> int:
        return int(self.entry["seed"])

    @property
    def agent(self) -> str:
        return str(self.entry["agent"])

    @property
    def metrics(self) -> dict[str, Any]:
        return self.entry["metrics"]

    @property
    def curve(self) -> list[dict[str, Any]]:
        from tl_core.campaign.runner import points

        return points(self.entry["curve"])

    @property
    def evaluation(self) -> dict[str, Any] | None:
        return self.entry.get("evaluation")

    def table(self) -> np.ndarray:
        """A tabular run's final Q table."""
        if "table" not in self.entry:
            raise LookupError(
                f"{self.experiment}/{self.variant} ships no tables ({self.agent} seed {self.seed})"
            )
        return _load_table(self.folder / self.entry["table"])

    def policy(self) -> NumpyActorCritic:
        if "policy" not in self.entry:
            raise LookupError(
                f"{self.experiment}/{self.variant} ships no policies ({self.agent} seed "
                f"{self.seed})"
            )
        return _load_policy(self.folder / self.entry["policy"])


class CampaignResults:
    """Every run written under a campaign folder (default: static/campaign), by run key."""

    def __init__(self, folder: Path = CAMPAIGN_DIR) -> None:
        from tl_core.campaign.experiments import INVESTIGATIONS

        investigations = {experiment.name for experiment in INVESTIGATIONS}
        self.folder = Path(folder)
        # by run key: the paper's experiments' runs; an investigation's run under its own key
        # only (one that measures a paper run another way shares its key: `variant_runs`)
        self.runs: dict[str, CampaignRun] = {}
        self.variants: dict[tuple[str, str], dict[str, Any]] = {}
        for path in sorted(self.folder.glob("*/*.json")):
            try:
                result = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError) as error:
                raise RuntimeError(f"{path} cannot be read: {error}") from None
            self.variants[(result["experiment"], result["variant"])] = result
        for (experiment, variant), result in sorted(
            self.variants.items(), key=lambda item: item[0][0] in investigations
        ):
            for entry in result["runs"]:
                run = CampaignRun(entry, self.folder, experiment, variant)
                self.runs.setdefault(entry["run_key"], run)

    def variant_runs(self, experiment: str, variant: str) -> list[CampaignRun]:
        """The runs of one committed variant, as its JSON lists them (none if not written)."""
        result = self.variants.get((experiment, variant))
        return [
            CampaignRun(entry, self.folder, experiment, variant)
            for entry in (result or {}).get("runs", [])
        ]

    def get(self, run_key: str) -> CampaignRun | None:
        return self.runs.get(run_key)

    def __contains__(self, run_key: str) -> bool:
        return run_key in self.runs


@functools.cache
def committed() -> CampaignResults:
    """The committed results of static/campaign, read once a process."""
    return CampaignResults()


@functools.lru_cache(maxsize=256)
def _load_table(path: Path) -> np.ndarray:
    table = np.load(path, allow_pickle=False)
    table.setflags(write=False)
    return table


@functools.lru_cache(maxsize=256)
def _load_policy(path: Path) -> NumpyActorCritic:
    from tl_core.checkpoints import load_checkpoint

    return load_checkpoint(path)["policy"]

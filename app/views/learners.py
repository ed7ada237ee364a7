"""The "Learner" dropdown of the tabular views: Q-learning, REINFORCE, or both side by side.

A shown agent is a `LearnerVariant`: the TA/PEB switches and the learner, trained from the
learner's preset. REINFORCE learns from whole episodes and has no value to bootstrap from, so
PEB does not apply to it: a PEB variant is shown for Q-learning only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from tl_core.agents.reinforce import softmax
from tl_core.presets import get_preset, resolve
from tl_core.runs import specs_for
from tl_core.time_limits import Switches

Q_LEARNING, REINFORCE, BOTH = "Q-learning", "REINFORCE", "Both"
LEARNER_OPTIONS = (Q_LEARNING, REINFORCE, BOTH)
ALGORITHMS = {Q_LEARNING: "qlearning", REINFORCE: "reinforce"}
# Okabe and Ito's vermillion and sky blue: apart from the Q-learners' colours, TA still blue
REINFORCE_COLORS = {False: (213, 94, 0), True: (86, 180, 233)}
NO_PEB_NOTE = (
    "*REINFORCE* learns from whole episodes' returns: it has no value to bootstrap from at "
    "a timeout, so PEB does not apply to it (its runs are trained without)."
)


@dataclass(frozen=True)
class LearnerVariant:
    """One shown agent: the switches and the learner. Reads like `Switches` where views and
    `tl_core.runs.specs_for` expect one."""

    switches: Switches
    learner: str = Q_LEARNING

    @property
    def algorithm(self) -> str:
        return ALGORITHMS[self.learner]

    @property
    def time_aware(self) -> bool:
        return self.switches.time_aware

    @property
    def peb(self) -> bool:
        return self.switches.peb

    @property
    def name(self) -> str:
        return self.switches.name

    @property
    def is_reinforce(self) -> bool:
        return self.learner == REINFORCE

    @property
    def label(self) -> str:
        """ "Standard", "TA", ... for Q-learning; "REINFORCE", "TA REINFORCE" otherwise."""
        if not self.is_reinforce:
            return self.switches.label
        return "TA REINFORCE" if self.time_aware else "REINFORCE"

    @property
    def color(self) -> tuple[int, int, int]:
        return REINFORCE_COLORS[self.time_aware] if self.is_reinforce else self.switches.color

    def apply(self, config):
        return self.switches.apply(config)


def shown_variants(learner: str, switches: list[Switches]) -> list[LearnerVariant]:
    """The agents to show for the dropdown's choice and the switches the view asks for."""
    learners = [Q_LEARNING, REINFORCE] if learner == BOTH else [learner]
    variants: list[LearnerVariant] = []
    for name in learners:
        for chosen in switches:
            if name == REINFORCE:
                chosen = Switches(chosen.time_aware, False)
            variant = LearnerVariant(chosen, name)
            if variant not in variants:
                variants.append(variant)
    return variants


def policies(tables: list[np.ndarray]) -> np.ndarray:
    """REINFORCE's stored tables (softmax preferences) as action probabilities, per seed."""
    return softmax(np.stack([np.asarray(table) for table in tables]))


class LearnerChoice:
    """Mixin of a `View`: the dropdown above the switches, and one preset per learner.

    The view's `preset` trains its Q-learners, `reinforce_preset` its REINFORCE agents; it
    calls `add_learner_menu()` in its `build()`, and `variants()` and `specs()` then give
    `LearnerVariant`s."""

    preset: str
    reinforce_preset: ClassVar[str]
    gui: Any
    ta_box: Any
    peb_box: Any
    compare_box: Any
    compare_variants: tuple[Switches, ...]

    def add_learner_menu(self) -> None:
        first = self.ta_box.order
        self.learner_menu = self.gui.add_dropdown(
            "Learner",
            LEARNER_OPTIONS,
            initial_value=Q_LEARNING,
            hint="Q-learning (values) or REINFORCE (a softmax policy by policy gradient); "
            "Both: side by side",
            order=first - 0.2,
        )
        self.no_peb_note = self.gui.add_markdown(NO_PEB_NOTE, order=first - 0.1, visible=False)
        self.learner_menu.on_update(lambda _event: self._learner_changed())

    def _learner_changed(self) -> None:
        self.no_peb_note.visible = self.learner_menu.value != Q_LEARNING
        self.settings_changed(0.0)  # type: ignore[attr-defined]

    def variants(self) -> list[LearnerVariant]:  # type: ignore[override]
        if self.compare_box.value:
            switches = list(self.compare_variants)
        else:
            switches = [Switches(bool(self.ta_box.value), bool(self.peb_box.value))]
        return shown_variants(str(self.learner_menu.value), switches)

    def specs(self) -> dict[str, list]:
        """Each variant's runs, from its learner's preset with the view's overrides."""
        overrides = self.overrides()  # type: ignore[attr-defined]
        seeds = self.seeds()  # type: ignore[attr-defined]
        groups = {}
        for variant in self.variants():
            preset = get_preset(self.preset_of(variant))
            config, _ = resolve(preset, overrides)
            groups[variant.label] = specs_for(preset.name, preset.kind, config, variant, seeds)
        self.config, _ = resolve(get_preset(self.preset), overrides)
        return groups

    def preset_of(self, variant: LearnerVariant) -> str:
        return self.reinforce_preset if variant.is_reinforce else self.preset

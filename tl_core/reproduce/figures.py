"""The registry of the paper's figures, by name, in the order of `tl reproduce all`.

Each figure lives in a module of its own and follows the `Figure` protocol of
`tl_core.reproduce.figure`, whose `Context`, `FigureResult` and `ClaimResult` are re-exported
here.
"""

from __future__ import annotations

from tl_core.reproduce.figure import ClaimResult, Context, Figure, FigureResult
from tl_core.reproduce.inverted_pendulum import InvertedPendulumValues
from tl_core.reproduce.last_moment import LastMoment
from tl_core.reproduce.mujoco_ta import MujocoTA
from tl_core.reproduce.peb_control import PEBControl
from tl_core.reproduce.photo_finish import PhotoFinish
from tl_core.reproduce.queue_of_cars import QueueOfCars
from tl_core.reproduce.replay import Replay
from tl_core.reproduce.two_goal import TwoGoal

__all__ = ["FIGURES", "ClaimResult", "Context", "Figure", "FigureResult"]

FIGURES: dict[str, type[Figure]] = {
    figure.name: figure
    for figure in (
        TwoGoal,
        LastMoment,
        QueueOfCars,
        MujocoTA,
        InvertedPendulumValues,
        PhotoFinish,
        PEBControl,
        Replay,
    )
}

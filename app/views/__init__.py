"""The dashboard's views: one module each; adding one is a file and a line here.

Each entry is id -> (title, "module:Class"). Modules load when a browser first opens their
view, so the server starts without importing torch or MuJoCo.
"""

from __future__ import annotations

import importlib

VIEWS: dict[str, tuple[str, str]] = {
    "two-goal": ("Two-Goal Gridworld (Fig. 1)", "app.views.two_goal:TwoGoalView"),
    "last-moment": ("The Last Moment problem", "app.views.last_moment:LastMomentView"),
    "queue-of-cars": ("Queue of Cars (Fig. 2)", "app.views.queue_of_cars:QueueOfCarsView"),
    "photo-finish": ("Hopper photo finish (Fig. 5)", "app.views.photo_finish:PhotoFinishView"),
    "peb-hopper": ("PEB hopper: it keeps hopping (Fig. 6)", "app.views.peb_hopper:PEBHopperView"),
    "walker": ("Walker2d (Fig. 6)", "app.views.walker:WalkerView"),
    "cube-pusher": ("Infinite Cube Pusher (Fig. 6)", "app.views.cube_pusher:CubePusherView"),
    "inverted-pendulum": (
        "InvertedPendulum values (Fig. 4)",
        "app.views.inverted_pendulum:InvertedPendulumView",
    ),
    "learning-curves": (
        "Learning curves (Figs. 3, 6, 7)",
        "app.views.learning_curves:LearningCurvesView",
    ),
    "probe-results": ("Check your own code (tl probe)", "app.views.probe_results:ProbeResultsView"),
}


def view_title(view_id: str) -> str:
    return VIEWS[view_id][0]


def load_view(view_id: str):
    module, _, name = VIEWS[view_id][1].partition(":")
    return getattr(importlib.import_module(module), name)

"""What the viewers of one stage share: scene nodes in viser's server-level scene.

viser sends every scene message a browser's own scene gets to that browser alone: with 30
browsers on one view, 30 copies of each frame's poses are made, queued and announced to the
server's event loop, each a system call and a hand-over of the interpreter's lock. A stage's
layer is drawn once, in the server-level scene (`server.scene`), which every browser receives.

It stays out of sight of the browsers that do not watch the stage: its content hangs under
frames of their own names, `.../s<stage id>`, added hidden to the server-level scene. A
browser that watches the stage adds a visible frame of the same name to its own scene;
viser's client draws a browser's own node in place of the server-level node of the same name
(its display rule), so the layer shows in that browser only, under that browser's own parent
frames (a lane's offset, its treadmill). Removing the browser's frame hides it again.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.mujoco_viser import MujocoScene


@dataclass
class StageLayer:
    """The shared content of a stage, posed by the stage's leader."""

    roots: list[str]  # hidden server-level frames; a browser shows each with a frame of its own
    scenes: list[MujocoScene]  # one per copy, or one whose offsets hold every copy
    extras: dict[str, Any] = field(default_factory=dict)  # a view's own (e.g. countdown bars)
    handles: list[Any] = field(default_factory=list)  # the roots and extras, to remove

    def remove(self) -> None:
        for scene in self.scenes:
            with contextlib.suppress(Exception):
                scene.remove()
        for handle in reversed(self.handles):
            with contextlib.suppress(Exception):
                handle.remove()
        self.scenes, self.handles = [], []


def hidden_root(scene: Any, name: str, handles: list[Any]) -> str:
    """A hidden server-level frame, `name`: what a browser's own frame of the name shows."""
    handles.append(scene.add_frame(name, show_axes=False, visible=False))
    return name


LayerBuilder = Callable[[int], StageLayer]  # a stage's id -> its layer

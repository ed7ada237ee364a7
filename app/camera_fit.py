"""A browser's camera kept fitted to its view's shot (`app.framing`) as the window changes.

`frame(shot)` aims the camera so the shot fills the canvas's free part. When the browser
reports a new canvas size (or field of view), the camera is fitted again, unless the user
has moved it since (orbiting, panning or zooming): their camera is theirs until the view
frames a new shot.
"""

from __future__ import annotations

import contextlib
import threading
import time
from typing import TYPE_CHECKING

import numpy as np

from app.framing import Camera, Shot, fit

if TYPE_CHECKING:
    import viser

# the canvas a camera is fitted to before the browser has reported its own: a 1280 x 720
# window less viser's docked panel
DEFAULT_SIZE = (896, 720)
DEFAULT_FOV = np.radians(75.0)
SETTLE_SECONDS = 1.0  # reports this soon after we moved the camera are its echo, not the user
TOLERANCE = 1e-3  # of the camera's distance: a report this close to ours is ours


class CameraFitter:
    def __init__(self, client: viser.ClientHandle) -> None:
        self.client = client
        self.shot: Shot | None = None
        self.aimed: Camera | None = None
        self.canvas: tuple[int, int, float] | None = None  # width, height, fov fitted to
        self.user_moved = False
        self._aimed_at = 0.0
        self._lock = threading.Lock()
        client.camera.on_update(self._reported)

    def frame(self, shot: Shot) -> Camera:
        """Fit the camera to `shot` now (and on later resizes, until the user moves it)."""
        with self._lock:
            self.shot, self.user_moved = shot, False
            return self._aim()

    @property
    def portrait(self) -> bool:
        """Whether the canvas is taller than wide (a phone's): views shorten their labels."""
        width, height, _ = self.canvas or self._canvas()
        return height > width

    def reframe(self, shot: Shot) -> None:
        """The view's content changed (it grew, a label got longer): fit the camera to the
        new shot, unless the user has moved it or the camera frames it already (`Shot.near`
        the shot it was fitted to: a fit is the costliest thing a frame may do, and each
        browser of a class does it at every episode's end)."""
        with self._lock:
            if self.shot is not None and self.aimed is not None and shot.near(self.shot):
                return
            self.shot = shot
            if not self.user_moved:
                self._aim()

    def _canvas(self) -> tuple[int, int, float]:
        camera = self.client.camera
        if camera.update_timestamp == 0.0:  # nothing reported yet
            return (*DEFAULT_SIZE, round(float(DEFAULT_FOV), 4))
        return _canvas_of(camera)

    def _aim(self) -> Camera:
        assert self.shot is not None
        self.canvas = width, height, fov = self._canvas()
        aimed = fit(self.shot, width, height, fov, label_scale(height))
        self.aimed, self._aimed_at = aimed, time.monotonic()
        with contextlib.suppress(Exception):  # the browser may have gone
            camera = self.client.camera
            camera.position = aimed.position
            camera.look_at = aimed.look_at
        return aimed

    def _reported(self, camera) -> None:
        with self._lock:
            if self.shot is None or self.aimed is None:
                return
            if not self.user_moved and time.monotonic() - self._aimed_at > SETTLE_SECONDS:
                self.user_moved = not _same(camera, self.aimed)
            if _canvas_of(camera) != self.canvas and not self.user_moved:
                self._aim()


def label_scale(height: int) -> float:
    """Device pixels per CSS pixel, as far as the canvas's size tells. The browser reports
    its canvas in device pixels (CSS pixels times its pixel ratio, which viser lowers by up
    to a quarter when frames are slow), while labels are sized in CSS pixels; no canvas
    taller than 1000 CSS pixels is assumed, so a HiDPI screen's labels are not taken for
    small ones (a too-large guess only leaves the scene a little smaller)."""
    return max(1.0, height / 1000)


def _canvas_of(camera) -> tuple[int, int, float]:
    return int(camera.image_width), int(camera.image_height), round(float(camera.fov), 4)


def _same(camera, aimed: Camera) -> bool:
    position, look_at = np.asarray(aimed.position), np.asarray(aimed.look_at)
    scale = TOLERANCE * max(float(np.linalg.norm(position - look_at)), 1e-6)
    return bool(
        np.linalg.norm(np.asarray(camera.position) - position) <= scale
        and np.linalg.norm(np.asarray(camera.look_at) - look_at) <= scale
    )

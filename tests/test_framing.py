"""The cameras' framing (`app.framing`, `app.camera_fit`): every point and label of a shot
lands inside the canvas's free part, as large as it fits, at the window sizes a class meets;
a resize fits again unless the user has moved the camera."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from app.camera_fit import SETTLE_SECONDS, CameraFitter
from app.framing import (
    MARGIN,
    Cover,
    Label,
    Shot,
    box,
    direction,
    fit,
    free_rects,
    projected,
)

FOV = math.radians(75.0)
# canvases: 1280x720, 1920x1080 and 1024x768 less viser's docked 384-px panel; a phone
CANVASES = [(896, 720), (1536, 1080), (640, 768), (390, 844)]
LABELS = (
    Label((-0.7, 0.0, 0.35), "standard (seed 1000)\npolicy after 2,000 steps", "center-right"),
    Label((-0.7, 1.5, 0.35), "TA (seed 0)\npolicy after 2,000,896 steps", "center-right"),
    Label((3.0, 1.5, 1.6), "last finish: 6.56 m", "bottom-center", 0.8),
)
LANES = Shot(
    np.concatenate([box((-1, y - 0.6, 0), (8, y + 0.6, 1.4)) for y in (0.0, 1.5)]),
    direction(38.0),
    LABELS,
)


def screen_boxes(shot: Shot, width: int, height: int):
    """Each point's and label's pixel box (left, top, right, bottom) under the fitted camera."""
    camera = fit(shot, width, height, FOV)
    points = projected(camera, shot.points, width, height, FOV)
    boxes = [(x, y, x, y) for x, y in points]
    for label in shot.labels:
        (x, y), (left, right, up, down) = (
            projected(camera, [label.position], width, height, FOV)[0],
            label.extents(),
        )
        boxes.append((x - left, y - up, x + right, y + down))
    return np.array(boxes)


@pytest.mark.parametrize("width,height", CANVASES)
def test_a_fitted_shot_lies_inside_the_free_part_and_fills_it_on_one_axis(width, height):
    [rect] = free_rects(width, height)
    boxes = screen_boxes(LANES, width, height)
    left, top, right, bottom = rect
    dx, dy = MARGIN * (right - left), MARGIN * (bottom - top)
    inside = (left + dx - 0.5, top + dy - 0.5, right - dx + 0.5, bottom - dy + 0.5)
    assert boxes[:, 0].min() >= inside[0] and boxes[:, 1].min() >= inside[1]
    assert boxes[:, 2].max() <= inside[2] and boxes[:, 3].max() <= inside[3]
    # as large as it fits: it touches both margins of one axis
    touches_x = boxes[:, 0].min() < inside[0] + 1 and boxes[:, 2].max() > inside[2] - 1
    touches_y = boxes[:, 1].min() < inside[1] + 1 and boxes[:, 3].max() > inside[3] - 1
    assert touches_x or touches_y


def test_on_a_phone_the_shot_stays_above_the_panels_sheet():
    [rect] = free_rects(390, 844)
    assert rect == (0.0, 0.0, 390, pytest.approx(844 * 0.4))
    boxes = screen_boxes(LANES, 390, 844)
    assert boxes[:, 3].max() <= 844 * 0.4


def test_a_tall_canvas_in_device_pixels_is_a_phones_too():
    [rect] = free_rects(1170, 2532)  # 390 x 844 CSS pixels at a pixel ratio of 3
    assert rect[3] == pytest.approx(2532 * 0.4)
    assert free_rects(1536, 1080) == [(0.0, 0.0, 1536, 1080)]


def test_labels_are_fitted_at_the_canvas_pixels_they_take():
    """A HiDPI canvas reports twice the pixels; its labels take twice as many of them."""
    camera = fit(LANES, 1792, 1440, FOV, label_scale=2.0)
    for label in LANES.labels:
        (x, _), (left, right, _, _) = (
            projected(camera, [label.position], 1792, 1440, FOV)[0],
            label.extents(),
        )
        assert 2 * left <= x <= 1792 - 2 * right


def test_a_plot_window_is_kept_clear_of_on_the_side_that_shows_the_shot_biggest():
    cover = Cover("bottom-left", 440, 400)
    rects = free_rects(896, 720, [cover])
    assert (456, 0.0, 896, 720) in rects and (0.0, 0.0, 896, 304) in rects
    shot = Shot(LANES.points, LANES.direction, LANES.labels, (cover,))
    boxes = screen_boxes(shot, 896, 720)
    window = (16, 720 - 16 - 400, 16 + 440, 720 - 16)
    overlaps = (
        (boxes[:, 0] < window[2])
        & (boxes[:, 2] > window[0])
        & (boxes[:, 1] < window[3])
        & (boxes[:, 3] > window[1])
    )
    assert not overlaps.any()
    assert boxes[:, 3].max() <= 304  # the wide shot goes above the window, not beside it


def test_a_label_too_wide_for_the_canvas_is_held_by_its_anchor_and_the_rest_still_fits():
    wide = Label((0.0, 0.0, 0.0), "x" * 200, "center-right")
    shot = Shot(box((0, 0, 0), (2, 1, 1)), direction(30.0), (wide,))
    camera = fit(shot, 390, 844, FOV)
    points = projected(camera, shot.points, 390, 844, FOV)
    assert points[:, 0].min() >= 0 and points[:, 0].max() <= 390
    assert points[:, 1].min() >= 0 and points[:, 1].max() <= 844 * 0.4


def test_labels_reach_from_their_anchor_as_viser_draws_them():
    left, right, up, down = Label((0, 0, 0), "abcd\nab", "center-right").extents()
    assert right == 0 and left > 0 and up == down
    left, right, up, down = Label((0, 0, 0), "ab", "bottom-center", 2.0).extents()
    assert left == right and down == 0 and up > 0
    small = Label((0, 0, 0), "ab", "bottom-center").extents()
    assert up == pytest.approx(2 * small[2])


class FakeCamera:
    """What `CameraFitter` reads and writes of viser's camera handle."""

    def __init__(self, width: int, height: int) -> None:
        self.image_width, self.image_height, self.fov = width, height, FOV
        self.update_timestamp = 1.0
        self.position, self.look_at = (0.0, -10.0, 5.0), (0.0, 0.0, 0.0)
        self.callbacks = []

    def on_update(self, callback):
        self.callbacks.append(callback)

    def report(self) -> None:
        for callback in self.callbacks:
            callback(self)


def test_a_resize_fits_again_until_the_user_moves_the_camera(monkeypatch):
    camera = FakeCamera(896, 720)
    fitter = CameraFitter(SimpleNamespace(camera=camera))
    aimed = fitter.frame(LANES)
    assert camera.position == aimed.position and camera.look_at == aimed.look_at
    clock = [1000.0]
    monkeypatch.setattr("app.camera_fit.time.monotonic", lambda: clock[0])
    fitter._aimed_at = clock[0]
    camera.image_width, camera.image_height = 1536, 1080  # the window grew
    camera.report()
    wider = fitter.aimed
    assert wider != aimed and camera.position == wider.position
    clock[0] += SETTLE_SECONDS + 0.1
    camera.report()  # the browser's echo of our own camera: not a move
    assert not fitter.user_moved
    camera.position = (5.0, -3.0, 2.0)  # the user orbits
    camera.report()
    assert fitter.user_moved
    camera.image_width, camera.image_height = 640, 768
    camera.report()
    assert camera.position == (5.0, -3.0, 2.0) and fitter.aimed == wider  # theirs stays
    fitter.frame(LANES)  # a new shot (another view, other settings) is framed again
    assert not fitter.user_moved and camera.position == fitter.aimed.position


def test_labels_that_would_pile_up_in_the_part_showing_the_shot_biggest_go_where_they_do_not():
    """The Last Moment's two lanes (the view's own shot) beside its plot window at 1280x720:
    above the window the shot is biggest, but the lanes' labels, their pixel size fixed, fall
    on each other there; beside it they keep apart, and that is where the shot goes."""
    from app.framing import CROWDED, _fit_in, label_overlap

    points, labels = [], []
    for y, name in ((0.0, "Standard"), (-3.6, "TA")):
        points += [box((-0.8, y - 0.8, -0.9), (3.8, y + 0.8, 0.9))]
        points += [np.array([(x, y - 1.75, -0.1) for x in np.arange(8) * 0.42 - 0.4])]
        labels += [
            Label((0.0, y - 0.8, -0.3), "A", "top-center", 1.3),
            Label((3.0, y - 0.8, -0.8), "B (trap: −1 per step)", "top-center", 1.1),
            Label((1.5, y, 0.85), "jump: +1", "bottom-center", 0.8),
            Label((-1.0, y, 0.1), name, "center-right"),
            Label((0.0, y, 0.65), "training…", "bottom-center"),
            Label((-0.7, y - 1.75, -0.1), "time left", "center-right", 0.8),
        ]
    cover = Cover("bottom-left", 440, 381)
    shot = Shot(np.concatenate(points), direction(53.0), tuple(labels), (cover,))
    above, beside = (0.0, 0.0, 892, 323), (456, 0.0, 892, 720)
    assert {above, beside} <= set(free_rects(892, 720, [cover]))
    biggest = _fit_in(shot, above, 892, 720, FOV, 1.0)
    apart = _fit_in(shot, beside, 892, 720, FOV, 1.0)
    assert biggest[0] < apart[0]  # above the window the shot is bigger...
    assert label_overlap(shot, biggest[1], 892, 720, FOV) > CROWDED  # ...and its labels pile up
    camera = fit(shot, 892, 720, FOV)
    assert label_overlap(shot, camera, 892, 720, FOV) <= CROWDED
    assert camera == apart[1]

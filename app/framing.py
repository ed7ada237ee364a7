"""Fit a view's camera to the window it is seen in.

A view describes what must be in sight as a `Shot`: world points (the corners of its floors,
grids, roads and arenas), its labels (an anchor in the world and a size in screen pixels:
viser draws labels at 12 px an em whatever their distance) and the direction it is seen
from. `fit` finds the nearest camera looking that way, shifted sideways and up as needed,
that keeps every point and every label inside the part of the canvas left free, with a
margin. Viser docks its control panel beside the canvas on a wide window, but on a narrow
one (a phone: under 576 px, or a canvas half again taller than wide) the panel is a sheet
over the lower 60% of the canvas; a view's
floating plot window covers a corner too. The free part is then the largest rectangle beside
those, whichever shows the content biggest.

The fit is exact for a pinhole camera: with the direction fixed, a point stays inside the
free rectangle's left and right edges for a range of sideways shifts that grows linearly
with the distance, so the smallest distance at which every point's range overlaps is found
by bisection (the overlap is concave in the distance), and the shift is the middle of the
overlap; likewise up and down.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

EM_PX = 12.0  # a label's em at font_screen_scale 1 (viser's label renderer)
CHAR_EM = 0.5  # the average width of a character, in ems (a little more than measured)
LINE_EM = 1.25  # a line's height, in ems
PAD_EM = 0.3  # the label's background around its text
MOBILE_WIDTH = 576  # below this many px, viser puts its panel in a sheet over the canvas
PHONE_ASPECT = 1.5  # a canvas this much taller than wide is taken for a phone's, whatever
# its size in device pixels (a docked desktop canvas is rarely so narrow)
SHEET_FRACTION = 0.6  # of the canvas's height, at most, under that sheet
MARGIN = 0.04  # of the free rectangle's size, on each side
CROWDED = 0.005  # share of the label area on other labels past which a framing is crowded
NEAR_METRES = 0.25  # a shot's points this close to a framed one's: the frame still holds it


@dataclass(frozen=True)
class Label:
    """A label's anchor (world) and what it says; its size on screen follows from the text."""

    position: Sequence[float]
    text: str
    anchor: str = "center-center"
    scale: float = 1.0  # font_screen_scale

    def extents(self) -> tuple[float, float, float, float]:
        """Pixels it reaches from its anchor: (left, right, up, down)."""
        lines = self.text.split("\n") or [""]
        em = EM_PX * self.scale
        width = (max(len(line) for line in lines) * CHAR_EM + 2 * PAD_EM) * em
        height = (len(lines) * LINE_EM + 2 * PAD_EM) * em
        vertical, horizontal = [*self.anchor.split("-"), "center"][:2]
        left, right = {
            "left": (0.0, width),
            "right": (width, 0.0),
        }.get(horizontal, (width / 2, width / 2))
        up, down = {
            "top": (0.0, height),
            "bottom": (height, 0.0),
        }.get(vertical, (height / 2, height / 2))
        return left, right, up, down


def labels_of(handles) -> tuple[Label, ...]:
    """The shown, non-empty labels among viser scene handles (their positions taken as world
    positions: their parents are not moved)."""
    return tuple(
        Label(tuple(handle.position), handle.text, handle.anchor, handle.font_screen_scale)
        for handle in handles
        if hasattr(handle, "anchor") and hasattr(handle, "text") and handle.text and handle.visible
    )


@dataclass(frozen=True)
class Cover:
    """A panel over a corner of the canvas (e.g. a floating plot window), in pixels."""

    corner: str  # "bottom-left", "top-right", ...
    width: float
    height: float
    margin: float = 16.0

    def scaled(self, factor: float) -> Cover:
        return Cover(self.corner, self.width * factor, self.height * factor, self.margin * factor)


@dataclass(frozen=True)
class Shot:
    """What a view's camera must show, seen along `direction` (from the content towards the
    camera; z is up)."""

    points: np.ndarray  # (n, 3) world points
    direction: Sequence[float]
    labels: tuple[Label, ...] = ()
    covers: tuple[Cover, ...] = field(default=())

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=float).reshape(-1, 3)
        if not len(points) and not self.labels:
            raise ValueError("a shot needs points or labels to show")
        object.__setattr__(self, "points", points)

    def near(self, other: Shot, metres: float = NEAR_METRES) -> bool:
        """Whether a camera fitted to `other` frames this shot as well: the same direction,
        covers and labels' texts (within a character a line) and anchors, and no point or
        label further than `metres` from where it was."""
        if (
            self.points.shape != other.points.shape
            or len(self.labels) != len(other.labels)
            or tuple(self.covers) != tuple(other.covers)
            or not np.allclose(self.direction, other.direction)
        ):
            return False
        if len(self.points) and np.abs(self.points - other.points).max() > metres:
            return False
        for mine, theirs in zip(self.labels, other.labels, strict=True):
            if mine.anchor != theirs.anchor or mine.scale != theirs.scale:
                return False
            lines, old = mine.text.split("\n"), theirs.text.split("\n")
            if len(lines) != len(old) or any(
                abs(len(a) - len(b)) > 1 for a, b in zip(lines, old, strict=True)
            ):
                return False
            if np.abs(np.subtract(mine.position, theirs.position)).max() > metres:
                return False
        return True


@dataclass(frozen=True)
class Camera:
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]


Rect = tuple[float, float, float, float]  # left, top, right, bottom, in px from the top left


def box(low: Sequence[float], high: Sequence[float]) -> np.ndarray:
    """The 8 corners of an axis-aligned box."""
    (x0, y0, z0), (x1, y1, z1) = low, high
    return np.array([(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], float)


def framed_shot(parts, view_angle: tuple[float, float], covers: Sequence[Cover] = ()) -> Shot:
    """The shot of scene parts that each say what of them must be in sight (`framed()`:
    points and labels)."""
    framed = [part.framed() for part in parts]
    if not framed:
        return Shot(np.zeros((1, 3)), direction(*view_angle), (), tuple(covers))
    points = np.concatenate([points for points, _ in framed])
    labels = tuple(label for _, labels in framed for label in labels)
    return Shot(points, direction(*view_angle), labels, tuple(covers))


def direction(elevation: float, azimuth: float = 0.0) -> np.ndarray:
    """Towards a camera `elevation` degrees above the ground, turned `azimuth` degrees from
    looking along +y."""
    el, az = math.radians(elevation), math.radians(azimuth)
    return np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])


def free_rects(width: float, height: float, covers: Sequence[Cover] = ()) -> list[Rect]:
    """The parts of a `width` x `height` canvas the content may go in: beside each cover or
    above or below it (`fit` takes the one that shows the content biggest)."""
    rects: list[Rect] = [(0.0, 0.0, width, height)]
    if (width < MOBILE_WIDTH and height > width) or height >= PHONE_ASPECT * width:
        # a phone's: viser's panel is a sheet over the lower part
        rects = [(0.0, 0.0, width, height * (1 - SHEET_FRACTION))]
    for cover in covers:
        rects = [part for rect in rects for part in _beside(rect, cover, width, height)]
    return [rect for rect in rects if _area(rect) > 0] or [(0.0, 0.0, width, height)]


def _beside(rect: Rect, cover: Cover, width: float, height: float) -> list[Rect]:
    """The rectangles of `rect` beside the cover and above or below it."""
    left, top, right, bottom = rect
    vertical, horizontal = cover.corner.split("-")
    x0 = cover.margin if horizontal == "left" else width - cover.margin - cover.width
    y0 = cover.margin if vertical == "top" else height - cover.margin - cover.height
    x1, y1 = x0 + cover.width, y0 + cover.height
    if x1 <= left or x0 >= right or y1 <= top or y0 >= bottom:
        return [rect]
    sideways = (max(left, x1), top, right, bottom) if horizontal == "left" else (
        left, top, min(right, x0), bottom
    )  # fmt: skip
    upright = (left, max(top, y1), right, bottom) if vertical == "top" else (
        left, top, right, min(bottom, y0)
    )  # fmt: skip
    return [sideways, upright]


def _area(rect: Rect) -> float:
    return max(0.0, rect[2] - rect[0]) * max(0.0, rect[3] - rect[1])


def fit(shot: Shot, width: float, height: float, fov: float, label_scale: float = 1.0) -> Camera:
    """The camera that shows the whole shot in a `width` x `height` px canvas with vertical
    field of view `fov` (radians), as large as it fits in any free part of the canvas;
    `label_scale`: canvas pixels per label pixel. Where a free part is too small for a
    label, the label may reach past its edge."""
    rects = free_rects(width, height, [cover.scaled(label_scale) for cover in shot.covers])
    fits = [_fit_in(shot, rect, width, height, fov, label_scale) for rect in rects]

    def preference(fitted: tuple[float, Camera]) -> tuple[bool, float]:
        # labels keep their pixel size as the shot shrinks: a part that shows it biggest can
        # pile the labels of two lanes on each other, where another part keeps them apart
        crowded = label_overlap(shot, fitted[1], width, height, fov, label_scale) > CROWDED
        return crowded, fitted[0]

    return min(fits, key=preference)[1]


def label_overlap(
    shot: Shot, camera: Camera, width: float, height: float, fov: float, label_scale: float = 1.0
) -> float:
    """The share of the shot's label area that lies on another label, seen by `camera`."""
    if len(shot.labels) < 2:
        return 0.0
    anchors = projected(
        camera, np.array([label.position for label in shot.labels]), width, height, fov
    )
    reach = np.array([label.extents() for label in shot.labels]) * label_scale  # l, r, up, down
    boxes = np.stack(
        [
            anchors[:, 0] - reach[:, 0],
            anchors[:, 1] - reach[:, 2],
            anchors[:, 0] + reach[:, 1],
            anchors[:, 1] + reach[:, 3],
        ],
        axis=1,
    )
    wide = np.minimum(boxes[:, None, 2], boxes[None, :, 2]) - np.maximum(
        boxes[:, None, 0], boxes[None, :, 0]
    )
    tall = np.minimum(boxes[:, None, 3], boxes[None, :, 3]) - np.maximum(
        boxes[:, None, 1], boxes[None, :, 1]
    )
    shared = np.clip(wide, 0, None) * np.clip(tall, 0, None)
    np.fill_diagonal(shared, 0.0)
    area = float(np.sum((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])))
    return float(shared.sum() / 2) / area if area > 0 else 0.0


def _fit_in(
    shot: Shot, rect: Rect, width: float, height: float, fov: float, label_scale: float
) -> tuple[float, Camera]:
    """(distance, camera) of the nearest camera that shows the shot inside `rect`."""
    forward = -np.asarray(shot.direction, dtype=float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    items = [(p, (0.0, 0.0, 0.0, 0.0)) for p in shot.points]
    items += [(np.asarray(label.position, float), label.extents()) for label in shot.labels]
    anchors = np.array([p for p, _ in items])
    centre = (anchors.min(axis=0) + anchors.max(axis=0)) / 2
    relative = anchors - centre
    xs, ys, zs = relative @ right, relative @ up, relative @ forward
    extents = np.array([e for _, e in items]) * label_scale
    focal = height / 2 / math.tan(fov / 2)
    left, top, right_edge, bottom = _margined(rect)
    # a point stays inside while its offset from the centre pixel does:
    # x_low <= focal (x - s) / z <= x_high, and likewise up (screen y grows downwards)
    x_low, x_high = _bounds(left - width / 2, right_edge - width / 2, extents[:, 0], extents[:, 1])
    y_low, y_high = _bounds(height / 2 - bottom, height / 2 - top, extents[:, 3], extents[:, 2])

    def overlaps(distance: float) -> tuple[float, float, float, float]:
        z = zs + distance
        s_low, s_high = np.max(xs - x_high * z / focal), np.min(xs - x_low * z / focal)
        t_low, t_high = np.max(ys - y_high * z / focal), np.min(ys - y_low * z / focal)
        return s_low, s_high, t_low, t_high

    def fits(distance: float) -> bool:
        s_low, s_high, t_low, t_high = overlaps(distance)
        return s_low <= s_high and t_low <= t_high

    size = float(np.ptp(anchors, axis=0).max()) or 1.0
    near = max(0.0, float(-zs.min())) + 0.05 * size
    low, high = near, near + size
    while not fits(high):
        low, high = high, high * 2
        if high > 1e6 * size:
            raise ValueError("the shot cannot be fitted")
    for _ in range(50):
        middle = (low + high) / 2
        low, high = (low, middle) if fits(middle) else (middle, high)
    s_low, s_high, t_low, t_high = overlaps(high)
    look_at = centre + (s_low + s_high) / 2 * right + (t_low + t_high) / 2 * up
    position = look_at - high * forward
    camera = Camera(tuple(map(float, position)), tuple(map(float, look_at)))  # type: ignore[arg-type]
    return high, camera


def _margined(rect: Rect) -> Rect:
    left, top, right, bottom = rect
    dx, dy = MARGIN * (right - left), MARGIN * (bottom - top)
    return left + dx, top + dy, right - dx, bottom - dy


def _bounds(low: float, high: float, below: np.ndarray, above: np.ndarray):
    """Per item, the range its anchor's pixel offset may take between `low` and `high`, its
    reach `below` and `above` it kept inside. As the camera backs away every item tends to
    the same pixel, so the ranges must share one: where they do not (labels too big for the
    free part), the biggest labels are held by their anchors alone."""
    below, above = below.copy(), above.copy()
    while True:
        item_low, item_high = low + below, high - above
        if item_low.max() < item_high.min():
            return item_low, item_high
        biggest = int(np.argmax(below + above))
        if below[biggest] + above[biggest] == 0:
            return np.full_like(below, low), np.full_like(above, high)
        below[biggest] = above[biggest] = 0.0


def projected(camera: Camera, points: np.ndarray, width: float, height: float, fov: float):
    """Pixel coordinates (x right, y down) of world points seen by `camera`."""
    position, target = np.asarray(camera.position), np.asarray(camera.look_at)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    relative = np.asarray(points, float).reshape(-1, 3) - position
    z = relative @ forward
    focal = height / 2 / math.tan(fov / 2)
    return np.stack(
        [width / 2 + focal * (relative @ right) / z, height / 2 - focal * (relative @ up) / z], 1
    )

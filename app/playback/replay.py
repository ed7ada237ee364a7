"""Replaying the end of every copy's last finished episode (slowly, say) from the states
recorded while it ran (`PlayingCopy.last_tail`, `keep_seconds` of them): how long the clip is,
and each copy's pose at a point of it. The player pauses its live episodes meanwhile.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco

from app.playback.playing_copy import PlayingCopy


def clip_length(copies: Sequence[PlayingCopy], seconds: float, dt: float) -> int | None:
    """Steps to replay: the last `seconds`, at most what the longest recorded end holds.
    None: no copy has finished an episode yet."""
    if not any(copy.last_tail for copy in copies):
        return None
    steps = max(1, round(seconds / dt))
    return min(steps, max(len(copy.last_tail) for copy in copies) - 1)


def replayed_pose(
    copy: PlayingCopy, cursor: float, length: int, interpolate: bool
) -> mujoco.MjData:
    """The copy's pose `cursor` steps into a clip of `length` steps: the clip ends at every
    copy's final state together. Sets the step on screen (`shown_step`) to the replayed one."""
    tail = copy.last_tail
    position = len(tail) - 1 - length + cursor
    position = min(max(position, 0.0), len(tail) - 1.0)
    low = int(position)
    high = min(low + 1, len(tail) - 1)
    fraction = position - low if interpolate else 0.0
    a, b = tail[low], tail[high]
    copy.shown_step = b.step if fraction > 0.5 else a.step
    qpos = a.qpos + fraction * (b.qpos - a.qpos)
    return copy.pose(qpos, b.mocap_pos if fraction > 0.5 else a.mocap_pos)

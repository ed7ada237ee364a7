"""One simulation shared by the players that play the same thing.

Players that play the same thing (the same environment, copies, time limit, speed and policy
snapshots: a class of browsers on one view) form a stage. The first of them that is playing
steps the environments (the leader) and publishes its copies' state after each frame; the
others (its mirrors) copy that state each frame and fire their own hooks from it, so the cost
of the physics does not grow with the number of browsers. A player that takes over as leader
(the old one stopped) starts fresh episodes.

A stage may also share what it draws (its `layer`, see `app.playback.stage_layer`): the
leader poses one set of scene nodes in the server-level scene for every viewer at once, so
neither the poses nor the frame's wake-ups of the server's event loop are made per browser.
"""

from __future__ import annotations

import contextlib
import itertools
import threading
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

from app.playback.playing_copy import CopyHook, PlayingCopy, StepHook

MIRRORED = (
    "step",
    "episodes",
    "episode_return",
    "info",
    "last_end",
    "finished",
    "hold",
    "policy",
    "policy_key",
    "policy_step",
    "obs",
    "last_tail",
)
MIRROR_LOG = 128  # steps of the leader's log a mirror looks at each frame (0.1 s at 10x)


@dataclass(frozen=True)
class Published:
    """A leader's state after a frame: what its mirrors copy."""

    debt: float
    copies: list[dict[str, Any]]
    poses: list | None


def publish(copies: Sequence[PlayingCopy], debt: float, poses: list | None) -> Published:
    """A snapshot of every copy's state and the poses just drawn, swapped in whole by the
    leader, so that its mirrors never wait for its lock."""
    states = []
    for copy in copies:
        state = {name: getattr(copy, name) for name in MIRRORED}
        state["qpos"], state["qvel"] = copy.data.qpos.copy(), copy.data.qvel.copy()
        state["mocap_pos"] = copy.data.mocap_pos.copy() if copy.model.nmocap else None
        state["previous_qpos"] = copy.previous_qpos.copy()
        state["log"] = tuple(copy.step_log)[-MIRROR_LOG:]
        states.append(state)
    return Published(debt, states, poses)


@dataclass(frozen=True)
class MirroredNews:
    """What a mirror's hooks hear about one copy since its last frame."""

    steps: list[tuple]  # the leader's step-log entries not reported yet
    started: bool  # a new episode began (or the mirror just joined)
    ended: bool  # the episode ended since the last frame
    missed_end: bool  # an episode ended and the next one began between two frames


def mirror_copy(mine: PlayingCopy, theirs: Mapping[str, Any], joined: bool) -> MirroredNews:
    """Give `mine` the leader's published state of its copy; `joined`: the first frame of this
    mirror behind this leader."""
    was_finished, episodes = mine.finished, mine.episodes
    mine.data.qpos[:] = theirs["qpos"]
    mine.data.qvel[:] = theirs["qvel"]
    if theirs["mocap_pos"] is not None:
        mine.data.mocap_pos[:] = theirs["mocap_pos"]
    mine.previous_qpos[:] = theirs["previous_qpos"]
    for name in MIRRORED:
        setattr(mine, name, theirs[name])
    steps = [entry for entry in theirs["log"] if entry[:2] > mine.seen]
    mine.seen = (mine.episodes, mine.step)
    started = joined or mine.episodes != episodes
    return MirroredNews(
        steps=steps,
        started=started,
        ended=mine.finished and not was_finished and not started,
        missed_end=started and not joined and not was_finished,
    )


class MirrorHooks(Protocol):
    on_step: StepHook | None
    on_episode_end: CopyHook | None
    on_episode_start: CopyHook | None


def report(copy: PlayingCopy, news: MirroredNews, hooks: MirrorHooks) -> None:
    """A mirror's hooks: the end it missed, the steps since its last frame, the start."""
    if news.missed_end and copy.last_tail and hooks.on_episode_end is not None:
        live = copy.data.qpos.copy()
        copy.data.qpos[:] = copy.last_tail[-1].qpos
        hooks.on_episode_end(copy)
        copy.data.qpos[:] = live
    if news.started and hooks.on_episode_start is not None:
        hooks.on_episode_start(copy)
    if hooks.on_step is not None:
        obs = copy.obs
        for _, _, reward, terminated, truncated, info, step_obs in news.steps:
            copy.obs = step_obs
            hooks.on_step(copy, reward, terminated, truncated, info)
        copy.obs = obs
    if news.ended and hooks.on_episode_end is not None:
        hooks.on_episode_end(copy)


class StageMember(Protocol):
    @property
    def playing(self) -> bool: ...

    @property
    def following(self) -> object | None:
        """The leader this player mirrors (None: it plays its own simulation)."""
        ...


class Layer(Protocol):
    """What a stage's viewers share in the server-level scene (`app.playback.stage_layer`)."""

    def remove(self) -> None: ...


@dataclass
class Stage:
    """The players that play one thing, in the order they joined, and the scene content
    they share (built by the first that asks for it, removed with the last member)."""

    id: int
    members: list[Any] = field(default_factory=list)
    layer: Layer | None = None


Member = TypeVar("Member", bound=StageMember)


class Stages:
    """The players of each stage."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._stages: dict[Hashable, Stage] = {}
        self._key_of: dict[Any, Hashable] = {}
        self._ids = itertools.count(1)

    def join(
        self, player: StageMember, key: Hashable, build_layer: Callable[[int], Layer] | None
    ) -> Stage:
        """The stage of `key`, `player` among its members (leaving the one it was on: what it
        plays changed). With `build_layer`, a stage of two members or more has its shared
        layer: built now by this player if nobody has yet (kept until the stage empties)."""
        emptied = None
        with self._lock:
            if self._key_of.get(player) != key:
                emptied = self._leave_locked(player)
                stage = self._stages.get(key)
                if stage is None:
                    stage = self._stages[key] = Stage(next(self._ids))
                stage.members.append(player)
                self._key_of[player] = key
            stage = self._stages[key]
        if emptied is not None:
            _remove_layer(emptied)
        # A layer for two members or more: one alone (a browser trying its own settings)
        # draws into its own scene, and nobody else pays for its layer's meshes.
        if build_layer is not None and stage.layer is None and len(stage.members) > 1:
            stage.layer = build_layer(stage.id)  # on the clock's thread: one builder at a time
            with self._lock:
                if self._stages.get(key) is not stage:  # emptied meanwhile
                    emptied = stage
            if emptied is stage:
                _remove_layer(stage)
        return stage

    def leader(self, player: Member, stage: Stage) -> Member:
        """The player whose simulation `player` shows this frame: the first of the stage that
        plays its own, or `player` itself."""
        with self._lock:
            for member in stage.members:
                if member is player or (member.playing and member.following is None):
                    return member
        return player

    def leave(self, player: StageMember) -> None:
        with self._lock:
            emptied = self._leave_locked(player)
        if emptied is not None:
            _remove_layer(emptied)

    def _leave_locked(self, player: StageMember) -> Stage | None:
        """`player` leaves its stage; the stage, if that emptied it."""
        key = self._key_of.pop(player, None)
        if key is None:
            return None
        stage = self._stages.get(key)
        if stage is None:
            return None
        if player in stage.members:
            stage.members.remove(player)
        if stage.members:
            return None
        del self._stages[key]
        return stage

    def count(self) -> int:
        """The stages that have members."""
        with self._lock:
            return len(self._stages)


def _remove_layer(stage: Stage) -> None:
    layer, stage.layer = stage.layer, None
    if layer is not None:
        with contextlib.suppress(Exception):  # a server that stopped has nothing to remove
            layer.remove()


STAGES = Stages()

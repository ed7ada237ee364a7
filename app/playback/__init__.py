"""Policies playing live in MuJoCo scenes: the engine behind the dashboard's MuJoCo views.

- `player`: `PolicyPlayer`, one view's copies stepped by their policies in real time, posed in
  its scenes `frame_hz` times a second, with hooks for what the view draws over them;
- `playing_copy`: `PlayingCopy`, one copy of the environment, its policy and its episode;
- `sharing`: the players of one scene in several browsers share one simulation (leader and
  mirrors);
- `replay`: the end of the copies' last finished episodes played again;
- `clock`: the one thread that plays every started player;
- `governor`: the share of its own frame rate every player plays at, lowered for all alike
  while the server's event loop falls behind (the pages say so).
"""

from typing import Any

__all__ = ["PlayingCopy", "PolicyPlayer", "untrained_policy"]


def __getattr__(name: str) -> Any:
    # On first use only: the player imports torch, and `tl serve` imports the governor at
    # start, before the first page, which must not wait for torch.
    if name == "PolicyPlayer":
        from app.playback.player import PolicyPlayer

        return PolicyPlayer
    if name in ("PlayingCopy", "untrained_policy"):
        from app.playback import playing_copy

        return getattr(playing_copy, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

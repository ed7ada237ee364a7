"""The PEB hopper (the paper's Fig. 6 and section 1): it keeps hopping.

Both agents trained on 200-step episodes (300 with the time-limit slider, the campaign's
other variant). At the time limit the PEB agent bootstraps from the
value of the state it reached (the limit is not the end of the task), the standard agent
treats it as a terminal state it cannot see coming (to it, any step ends the episode with a
chance of about 1 in 200). Played here without a limit
(up to 10^6 steps, as evaluated), the PEB hopper keeps hopping past the limit while the standard
one falls soon after it.
Each lane follows its hopper and counts its steps; a fall is announced before the restart.

`PEBLocomotionView` is the view for any such locomotion task (Walker2d reuses it).
"""

from __future__ import annotations

from app.exports import Table
from app.playback.playing_copy import PlayingCopy
from app.views import view_title
from app.views.mujoco_view import Lane, MujocoView, metres
from tl_core.time_limits import PEB, STANDARD


class PEBLocomotionView(MujocoView):
    """A locomotion task trained on partial episodes and played without a time limit."""

    compare_variants = (PEB, STANDARD)
    default_compare = True
    follow = True
    include_static = False
    floor = (-12.0, 12.0)
    label_position = (0.0, 0.0, 1.7)
    label_stagger = (0.0, 0.0, 0.5)
    view_angle = (22.0, 25.0)
    lane_box = ((-1.5, -0.6, 0.0), (2.0, 0.6, 1.7))  # around the followed copy
    restart_delay = 1.5

    def play_time_limit(self) -> int:
        return int(self.config.final_eval_limit)

    def build_controls(self) -> None:
        self.falls: dict[int, int] = {}  # copy index -> falls seen in this browser

    def decorate(self, lane: Lane) -> None:
        self.falls[lane.copy.index] = 0

    def on_episode_end(self, lane: Lane) -> None:
        end = lane.copy.last_end
        if end is not None and end.terminated:
            self.falls[lane.copy.index] += 1

    def status_lines(self, copy: PlayingCopy) -> list[str]:
        end = copy.last_end
        if copy.finished and end is not None:
            now = (
                f"fell at step {end.steps:,}" if end.terminated else f"ran all {end.steps:,} steps"
            )
        else:
            now = f"step {copy.step:,}, {metres(copy.drawn.xpos[1][0])}"
        lines = [now]
        falls = self.falls.get(copy.index, 0)
        if end is not None and not copy.finished:
            last = f"fell at step {end.steps:,}" if end.terminated else "ran to the limit"
            lines.append(f"last episode {last}; falls: {falls}")
        return lines

    def export_table(self) -> Table:
        """The lanes (`MujocoView.export_table`) and the falls seen in this browser."""
        lanes = super().export_table()
        falls = {lane.copy.label: self.falls.get(lane.copy.index, 0) for lane in list(self.lanes)}
        return Table.of((*lanes.columns, "falls"), [(*r, falls.get(r[0])) for r in lanes.rows])


class PEBHopperView(PEBLocomotionView):
    id = "peb-hopper"
    title = view_title("peb-hopper")
    preset = "hopper-peb"
    campaign = ("fig6-hopper", ("T200", "T300"))
    time_limit_range = (100, 1000)  # the training episodes' limit: play has none
    summary = (
        "Hopper-v5 trained on 200-step episodes (the Time limit T slider: 300 plays the "
        "campaign's other setting), played here without a time limit (up to 10^6 steps). PEB "
        "bootstraps at the timeouts and learns a gait that outlasts them: on every campaign "
        "seed at T=200, though few hop the paper's 10^6 steps (lesson 8 gives the numbers); "
        "the standard agent treats them as the end of the world and falls soon after."
    )

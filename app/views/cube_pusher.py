"""The Infinite Cube Pusher (the paper's Fig. 6, right): a task with no end.

The ball (red) pushes the cube (blue) onto the target (green disc); each touch scores and
moves the target away, forever. Trained on 50-step episodes (the paper's way to diversify
experience without reward shaping), played here on 1000 steps, as evaluated: the PEB agent
bootstraps at the 50-step timeouts and learns the time-unlimited task, the standard agent
learns that whatever is not reached within 50 steps is worth nothing.
"""

from __future__ import annotations

from app.playback.playing_copy import PlayingCopy
from app.views import view_title
from app.views.mujoco_view import Lane, MujocoView, mix
from tl_core.time_limits import PEB, STANDARD

ARENA_GAP = 2.4  # metres between the arenas' centres (the walls span 1.8 m)
PLATE_SIZE = 2.1


def targets_reached(copy: PlayingCopy) -> int:
    return int(copy.info.get("targets_reached", 0))


class CubePusherView(MujocoView):
    id = "cube-pusher"
    title = view_title("cube-pusher")
    preset = "cube-pusher-peb"
    campaign = ("fig6-cube-pusher", ("T50",))
    compare_variants = (PEB, STANDARD)
    default_compare = True
    lane_step = (ARENA_GAP, 0.0, 0.0)
    tint = 0.0  # the ball, cube and target keep their colours; the plate says which agent
    label_position = (0.0, PLATE_SIZE / 2, 0.05)
    label_anchor = "bottom-center"
    view_angle = (68.0, 0.0)
    lane_box = ((-0.9, -0.9, 0.0), (0.9, 0.9, 0.2))  # the arena inside its walls
    restart_delay = 1.0
    summary = (
        "The Infinite Cube Pusher: the ball (red) pushes the cube (blue) onto the target "
        "(green); every touch scores and moves the target. Trained on 50 steps, played on "
        "1000: PEB learns the endless task, the standard agent only what fits in 50 steps."
    )

    def play_time_limit(self) -> int:
        return int(self.config.final_eval_limit)

    def decorate(self, lane: Lane) -> None:
        lane.add(
            self.scene.add_box(
                f"{lane.world_name}/plate",
                color=mix(lane.color, (255, 255, 255), 0.45),
                dimensions=(PLATE_SIZE, PLATE_SIZE, 0.01),
                position=(0.0, 0.0, -0.007),
            )
        )

    def status_lines(self, copy: PlayingCopy) -> list[str]:
        lines = [f"{targets_reached(copy)} targets reached, step {copy.step} / {copy.time_limit}"]
        end = copy.last_end
        if end is not None:
            lines.append(f"last episode: {int(end.info.get('targets_reached', 0))} targets")
        return lines

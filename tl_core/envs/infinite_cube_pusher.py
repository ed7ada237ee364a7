"""The Infinite Cube Pusher (section 3.3 of the paper): an infinite-horizon MuJoCo task.

A ball on a horizontal plane ("torque-controlled" in the paper; here the action is the force
on it) pushes a cube to a target. Once the cube touches the target the agent is rewarded and
the target moves away from the cube to a new random position, so the task has no terminal
state and can go on forever. The terrain is surrounded by fixed bounding walls whose inner
edge stops the cube but not the ball, so the agent can still move the cube when it is stuck in
a corner. There is no reward shaping: training episodes are limited to 50 steps (enough to push
the cube to one target in most cases) to diversify the experience, and evaluation episodes to
1000 steps to reach several targets. Both limits are
Gymnasium's `TimeLimit` (truncation): `gymnasium.make("tl/InfiniteCubePusher-v0")` gives 50,
`gymnasium.make("tl/InfiniteCubePusher-v0", max_episode_steps=1000)` the evaluation limit.
`terminated` is always False.

The model is `infinite_cube_pusher.xml` (metres, kilograms, newtons, seconds):

- the arena is the square |x|, |y| < `ARENA_HALF_SIZE` = 0.6 inside the walls' inner edges
  (1.2 m, six cube widths, across);
- the cube (half-size `CUBE_HALF_SIZE` = 0.1, mass 1) slides in x and y and turns about z,
  against a viscous damping of 2 N s/m and a dry friction of 0.5 N;
- the ball (radius `BALL_RADIUS` = 0.1, mass 1) slides in x and y; the action is the horizontal
  force on it, `Box(-1, 1, (2,))` scaled by the actuators' gear (20 N), against a viscous
  damping of 5 N s/m (top speed about 3.5 m/s, 0.35 m per step);
- both bodies stay on the plane by construction (no vertical, roll or pitch joints), so the
  floor is drawn but collides with nothing, and its friction is the joints' damping and dry
  friction (`frictionloss`).

Contact filtering (MuJoCo's contype/conaffinity bits): the cube collides with the ball and the
walls, the ball never with the walls. The ball is held in the arena by its joint ranges instead:
its centre can go `BALL_LIMIT` = 0.8, one cube width past the walls' inner edge, far enough to
get behind a cube in a corner. The target is a visual-only disc (radius `TARGET_RADIUS` = 0.1)
on a mocap body; its position is `data.mocap_pos[0]`.

Observation, `Box(float32, (13,))`, in this order (the `OBS_*` slices):

    0:2   ball position (x, y)          `OBS_BALL_POS`
    2:4   cube position (x, y)          `OBS_CUBE_POS`
    4:6   target position (x, y)        `OBS_TARGET_POS`
    6:8   ball velocity (x, y)          `OBS_BALL_VEL`
    8:10  cube velocity (x, y)          `OBS_CUBE_VEL`
    10:12 cube rotation about z as (cos, sin)   `OBS_CUBE_ROT`
    12    cube angular velocity about z         `OBS_CUBE_ANGVEL`

clipped to the bounds `OBS_HIGH` (±2 m, ±10 m/s, ±1, ±100 rad/s), which the simulation stays
well inside.

The paper's state is "the coordinates of the ball, the cube, and the target, the velocities of
the ball and the cube, and the rotation of the cube"; we count the cube's spin as part of its
velocity, which makes the observation the full (Markov) state of the simulation.

Reward: 1 on a step at whose end the cube touches the target, 0 otherwise. "Touches" means the
cube's centre is within `TOUCH_DISTANCE` = `TARGET_RADIUS` + `CUBE_HALF_SIZE` = 0.2 of the
target's centre in the plane. The target then moves at once to a uniformly random position
where the cube's centre can be (|x|, |y| <= 0.5) at least `MIN_TARGET_DISTANCE` = 0.4 (two
cube widths, a third of the arena's width) from the cube, so a touch is rewarded once.
`info["targets_reached"]` (and the attribute `targets_reached`) counts the targets reached since
the last reset.

Reset: the cube (uniform yaw), the ball and the target are placed uniformly at random in the
arena, the ball not overlapping the cube, the target just out of touch of the cube (at least
`START_TARGET_DISTANCE` = 0.25 away); all velocities zero. A reset target may thus lie close
to the cube, which is what lets an agent without reward shaping find its first rewards on the
short training episodes (section 3.3); a target that moves after a touch is always far.
All randomness comes from `self.np_random` (seeded by `reset(seed=)`).

Why these sizes: the paper gives none, and with a 2 m arena, 2 N of dry friction on the cube
and 0.05 s steps a uniformly random policy scored in only about 0.15% of its 50-step episodes,
too rarely for PPO with partial-episode bootstrapping to reach a single target after 300k
training steps. In the 1.2 m arena with 0.5 N of friction and 0.1 s steps about 3-4% of random
episodes score and PPO (seed 0) pushes the cube to targets after some 200k steps, while the task
keeps its character: a scripted pusher that goes round the cube and pushes it reaches about 60
targets in 1000 steps and its first target after about 14 steps (median), within the 50-step
training limit from nearly every start. (With 0.05 s steps the same arena gives random
episodes a reward about 1.5% of the time, and PPO learned on seed 0 but on seed 1 never.)

One step is `frame_skip` (default 20) physics steps of 5 ms: 0.1 s, 10 steps a second, so the
50-step training episodes last 5 s of simulated time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

XML_PATH = Path(__file__).with_name("infinite_cube_pusher.xml")

ARENA_HALF_SIZE = 0.6  # the walls' inner edges are at x, y = ±0.6
CUBE_HALF_SIZE = 0.1
BALL_RADIUS = 0.1
TARGET_RADIUS = 0.1
TARGET_REWARD = 1.0  # per target reached, the task's only reward
BALL_LIMIT = ARENA_HALF_SIZE + 2 * CUBE_HALF_SIZE  # the ball's joint ranges: ±0.8
TOUCH_DISTANCE = TARGET_RADIUS + CUBE_HALF_SIZE  # cube centre to target centre, in the plane
MIN_TARGET_DISTANCE = 2 * (2 * CUBE_HALF_SIZE)  # a moved target is two cube widths away
START_TARGET_DISTANCE = TOUCH_DISTANCE + 0.05  # a reset target is just out of touch
TARGET_HALF_RANGE = ARENA_HALF_SIZE - CUBE_HALF_SIZE  # targets lie where the cube's centre can be

DEFAULT_FRAME_SKIP = 20
TRAIN_TIME_LIMIT = 50
EVAL_TIME_LIMIT = 1000

OBS_BALL_POS = slice(0, 2)
OBS_CUBE_POS = slice(2, 4)
OBS_TARGET_POS = slice(4, 6)
OBS_BALL_VEL = slice(6, 8)
OBS_CUBE_VEL = slice(8, 10)
OBS_CUBE_ROT = slice(10, 12)
OBS_CUBE_ANGVEL = 12
OBS_SIZE = 13
# The observation's bounds: positions ±2 m (the ball's centre stays within about ±0.83),
# velocities ±10 m/s (the ball's top speed is about 4), spin ±100 rad/s (seen: about 20).
# The observation is clipped to them, which in practice never bites.
OBS_HIGH = np.array([2.0] * 6 + [10.0] * 4 + [1.0, 1.0, 100.0], dtype=np.float32)

# qpos / qvel indices (the joints' order in the XML)
BALL_X, BALL_Y, CUBE_X, CUBE_Y, CUBE_YAW = range(5)


class InfiniteCubePusherEnv(gym.Env[np.ndarray, np.ndarray]):
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        render_mode: str | None = None,
        frame_skip: int = DEFAULT_FRAME_SKIP,
        width: int = 640,
        height: int = 480,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unsupported render_mode {render_mode!r}")
        if frame_skip < 1:
            raise ValueError("frame_skip must be at least 1")
        self.render_mode = render_mode
        self.frame_skip = int(frame_skip)
        self.width, self.height = width, height

        self.model = mujoco.MjModel.from_xml_path(str(XML_PATH))
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, height)
        self.data = mujoco.MjData(self.model)
        self._check_model()
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-OBS_HIGH, OBS_HIGH, dtype=np.float32)

        self.targets_reached = 0
        self._renderer: mujoco.Renderer | None = None
        mujoco.mj_forward(self.model, self.data)

    def _check_model(self) -> None:
        """The constants above describe the XML; fail loudly if the two disagree."""
        model = self.model
        names = [model.joint(i).name for i in range(model.njnt)]
        wall = model.geom("wall_east")
        checks = {
            "joints": names == ["ball_x", "ball_y", "cube_x", "cube_y", "cube_yaw"],
            "sizes": (model.nq, model.nv, model.nu, model.nmocap) == (5, 5, 2, 1),
            "ball range": all(
                np.allclose(model.joint(j).range, [-BALL_LIMIT, BALL_LIMIT])
                for j in ("ball_x", "ball_y")
            ),
            "ball radius": np.isclose(model.geom("ball").size[0], BALL_RADIUS),
            "cube size": np.allclose(model.geom("cube").size, CUBE_HALF_SIZE),
            "target radius": np.isclose(model.geom("target").size[0], TARGET_RADIUS),
            "arena": np.isclose(wall.pos[0] - wall.size[0], ARENA_HALF_SIZE),
        }
        wrong = [name for name, ok in checks.items() if not ok]
        if wrong:
            raise ValueError(f"{XML_PATH.name} disagrees with the module's constants: {wrong}")

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep) * self.frame_skip

    # --- state -----------------------------------------------------------------------------

    @property
    def ball_position(self) -> np.ndarray:
        return self.data.qpos[BALL_X : BALL_Y + 1].copy()

    @property
    def cube_position(self) -> np.ndarray:
        return self.data.qpos[CUBE_X : CUBE_Y + 1].copy()

    @property
    def cube_yaw(self) -> float:
        return float(self.data.qpos[CUBE_YAW])

    @property
    def target_position(self) -> np.ndarray:
        return self.data.mocap_pos[0, :2].copy()

    def place(
        self,
        ball: ArrayLike,
        cube: ArrayLike,
        target: ArrayLike | None = None,
        cube_yaw: float = 0.0,
        qvel: ArrayLike | None = None,
    ) -> None:
        """Put the ball, the cube and (if given) the target at these (x, y), the cube at this
        yaw, the velocities to `qvel` (default zero), and recompute the derived quantities."""
        self.data.qpos[BALL_X : BALL_Y + 1] = ball
        self.data.qpos[CUBE_X : CUBE_Y + 1] = cube
        self.data.qpos[CUBE_YAW] = cube_yaw
        self.data.qvel[:] = 0.0 if qvel is None else qvel
        if target is not None:
            self.data.mocap_pos[0, :2] = target
        mujoco.mj_forward(self.model, self.data)

    def _uniform_point(self, half_range: float) -> np.ndarray:
        return self.np_random.uniform(-half_range, half_range, size=2)

    def _sample_target(self, cube: np.ndarray, min_distance: float = MIN_TARGET_DISTANCE):
        while True:
            target = self._uniform_point(TARGET_HALF_RANGE)
            if np.linalg.norm(target - cube) >= min_distance:
                return target

    def _touching(self) -> bool:
        return bool(np.linalg.norm(self.cube_position - self.target_position) <= TOUCH_DISTANCE)

    def _get_obs(self) -> np.ndarray:
        obs = np.empty(OBS_SIZE, dtype=np.float32)
        obs[OBS_BALL_POS] = self.data.qpos[BALL_X : BALL_Y + 1]
        obs[OBS_CUBE_POS] = self.data.qpos[CUBE_X : CUBE_Y + 1]
        obs[OBS_TARGET_POS] = self.data.mocap_pos[0, :2]
        obs[OBS_BALL_VEL] = self.data.qvel[BALL_X : BALL_Y + 1]
        obs[OBS_CUBE_VEL] = self.data.qvel[CUBE_X : CUBE_Y + 1]
        yaw = self.data.qpos[CUBE_YAW]
        obs[OBS_CUBE_ROT] = np.cos(yaw), np.sin(yaw)
        obs[OBS_CUBE_ANGVEL] = self.data.qvel[CUBE_YAW]
        return np.clip(obs, -OBS_HIGH, OBS_HIGH)

    # --- Gymnasium API ---------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        # The cube's corners stay off the walls at any yaw.
        cube = self._uniform_point(ARENA_HALF_SIZE - CUBE_HALF_SIZE * np.sqrt(2.0))
        cube_yaw = float(self.np_random.uniform(-np.pi, np.pi))
        while True:
            ball = self._uniform_point(ARENA_HALF_SIZE - BALL_RADIUS)
            if np.linalg.norm(ball - cube) > BALL_RADIUS + CUBE_HALF_SIZE * np.sqrt(2.0):
                break
        target = self._sample_target(cube, START_TARGET_DISTANCE)
        self.place(ball, cube, target, cube_yaw)
        self.targets_reached = 0
        return self._get_obs(), {"targets_reached": 0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,):
            raise ValueError(f"expected an action of shape (2,), got {action.shape}")
        self.data.ctrl[:] = np.clip(action, -1.0, 1.0)
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        reward = 0.0
        if self._touching():
            reward = TARGET_REWARD
            self.targets_reached += 1
            self.data.mocap_pos[0, :2] = self._sample_target(self.cube_position)
        # mj_step leaves the poses (xpos, geom_xpos, ...) one physics step behind qpos; bring
        # them, and the moved target, up to date for whoever reads `data` (a viewer).
        mujoco.mj_forward(self.model, self.data)
        info = {"targets_reached": self.targets_reached}
        return self._get_obs(), reward, False, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height=self.height, width=self.width)
        self._renderer.update_scene(self.data, camera="top")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

"""The MuJoCo -> viser bridge: a model's geoms as viser meshes, posed from `MjData`.

Geoms are turned into triangle meshes in their own frame (viser has no capsule primitive, so
capsules, cylinders and ellipsoids are built with trimesh). Geoms that look the same (type,
size, colour) are drawn as one batched mesh whose instances are every such geom of every copy
of the model in the scene, so a frame costs two messages per distinct geom, however many
bodies and copies there are. Geoms fixed to the world (the floor) are drawn once.

Viser renders in the browser (three.js), so none of this needs a GPU or a display.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
import trimesh
from viser._messages import SceneNodeUpdateMessage

PLANE_HALF_SIZE = 20.0  # a MuJoCo plane of size 0 is infinite; drawn this large
GEOM_NAMES = {
    mujoco.mjtGeom.mjGEOM_PLANE: "plane",
    mujoco.mjtGeom.mjGEOM_HFIELD: "hfield",
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_BOX: "box",
    mujoco.mjtGeom.mjGEOM_MESH: "mesh",
}


def geom_mesh(model: mujoco.MjModel, geom: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (float32, in the geom's frame) and faces (int32) of one geom."""
    kind = int(model.geom_type[geom])
    size = model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        hx = size[0] if size[0] > 0 else PLANE_HALF_SIZE
        hy = size[1] if size[1] > 0 else PLANE_HALF_SIZE
        mesh = trimesh.creation.box(extents=(2 * hx, 2 * hy, 0.002))
        mesh.apply_translation((0, 0, -0.001))
    elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=(12, 12))
    elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.apply_scale(size[:3])
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24)
    elif kind == mujoco.mjtGeom.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2 * size[:3])
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh_id = int(model.geom_dataid[geom])
        start, count = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
        face_start, face_count = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
        vertices = model.mesh_vert[start : start + count]
        faces = model.mesh_face[face_start : face_start + face_count]
        return vertices.astype(np.float32), faces.astype(np.int32)
    elif kind == mujoco.mjtGeom.mjGEOM_HFIELD:
        mesh = _heightfield(model, int(model.geom_dataid[geom]))
    else:
        raise ValueError(f"geom {geom} has a type viser cannot draw: {kind}")
    return mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32)


def _heightfield(model: mujoco.MjModel, hfield: int) -> trimesh.Trimesh:
    rows, cols = int(model.hfield_nrow[hfield]), int(model.hfield_ncol[hfield])
    sx, sy, sz, _ = model.hfield_size[hfield]
    start = model.hfield_adr[hfield]
    heights = model.hfield_data[start : start + rows * cols].reshape(rows, cols) * sz
    xs, ys = np.meshgrid(np.linspace(-sx, sx, cols), np.linspace(-sy, sy, rows))
    vertices = np.stack([xs, ys, heights], -1).reshape(-1, 3)
    faces = []
    for r in range(rows - 1):
        for c in range(cols - 1):
            i = r * cols + c
            faces += [(i, i + 1, i + cols), (i + 1, i + cols + 1, i + cols)]
    return trimesh.Trimesh(vertices, np.array(faces), process=False)


def geom_color(model: mujoco.MjModel, geom: int) -> tuple[tuple[int, int, int], float]:
    """RGB (0-255) and opacity: the geom's material colour if it has one, else its rgba."""
    material = int(model.geom_matid[geom])
    # A textured material (Gymnasium's MuJoCo tasks) is approximated by the geom's own colour.
    plain_material = material >= 0 and model.mat_texid[material].max() < 0
    rgba = model.mat_rgba[material] if plain_material else model.geom_rgba[geom]
    rgb = tuple(round(255 * float(c)) for c in rgba[:3])
    return rgb, float(rgba[3])  # type: ignore[return-value]


def send_poses(handle, positions: np.ndarray, wxyzs: np.ndarray) -> None:
    """Set a batched mesh's instance poses in one message.

    Assigning `batched_positions` and `batched_wxyzs` sends one message each and casts and
    compares both arrays on the way; a live scene does it for every group of every browser
    50 times a second. This keeps the handle's state and queues both in one update. Should
    viser's internals change, it falls back on the public setters (tests/test_mujoco_viser.py
    checks that the fast path is taken).
    """
    impl = getattr(handle, "_impl", None)
    queue = getattr(getattr(impl, "api", None), "_queue_scene_message", None)
    props = getattr(impl, "props", None)
    if queue is None or props is None or getattr(impl, "removed", False):
        handle.batched_positions = positions
        handle.batched_wxyzs = wxyzs
        return
    props.batched_positions = positions
    props.batched_wxyzs = wxyzs
    queue(
        SceneNodeUpdateMessage(
            impl.name, {"batched_positions": positions.copy(), "batched_wxyzs": wxyzs.copy()}
        )
    )


@dataclass
class GeomGroup:
    """Geoms drawn by one batched mesh: their ids, and the batched mesh's handle."""

    signature: tuple
    geoms: list[int]
    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[int, int, int]
    opacity: float
    handle: object = None


@dataclass
class MujocoScene:
    """Copies of one MuJoCo model in a viser scene, side by side, posed from their `MjData`.

    `offsets[i]` shifts copy i in the world; `opacity` below 1 draws translucent copies (a
    ghost). `update(datas)` poses every copy; only geoms on moving bodies are sent.
    """

    scene: object
    model: mujoco.MjModel
    name: str
    offsets: Sequence[Sequence[float]] = ((0.0, 0.0, 0.0),)
    opacity: float = 1.0
    include_static: bool = True
    # each group's colour per instance (copy-major), from the group (None: the geoms' own)
    instance_colors: Callable[[GeomGroup], np.ndarray] | None = None
    groups: list[GeomGroup] = field(default_factory=list)
    static_handles: list[object] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.offsets = np.asarray(self.offsets, dtype=float).reshape(-1, 3)
        model = self.model
        moving: dict[tuple, GeomGroup] = {}
        for geom in range(model.ngeom):
            rgb, alpha = geom_color(model, geom)
            if alpha <= 0.0:
                continue  # invisible geoms (collision-only sites) stay invisible
            if int(model.geom_bodyid[geom]) == 0:
                if self.include_static:
                    self._add_static(geom, rgb, alpha)
                continue
            signature = (
                int(model.geom_type[geom]),
                tuple(np.round(model.geom_size[geom], 6)),
                int(model.geom_dataid[geom]),
                rgb,
                round(alpha, 3),
            )
            if signature not in moving:
                vertices, faces = geom_mesh(model, geom)
                moving[signature] = GeomGroup(signature, [], vertices, faces, rgb, alpha)
            moving[signature].geoms.append(geom)
        self.groups = list(moving.values())
        identity = np.tile([1.0, 0.0, 0.0, 0.0], (self.instances_per_group, 1))
        for index, group in enumerate(self.groups):
            count = len(group.geoms) * len(self.offsets)
            group.handle = self.scene.add_batched_meshes_simple(
                f"{self.name}/group{index}",
                vertices=group.vertices,
                faces=group.faces,
                batched_wxyzs=identity[:count],
                batched_positions=np.zeros((count, 3)),
                batched_colors=(
                    group.color if self.instance_colors is None else self.instance_colors(group)
                ),
                opacity=self._opacity(group.opacity),
                lod="off",
            )

    @property
    def instances_per_group(self) -> int:
        return max((len(g.geoms) for g in self.groups), default=1) * len(self.offsets)

    def _opacity(self, alpha: float) -> float | None:
        """A geom's own alpha times the scene's opacity (None: opaque)."""
        combined = alpha * self.opacity
        return combined if combined < 1 else None

    def _add_static(self, geom: int, rgb, alpha: float) -> None:
        vertices, faces = geom_mesh(self.model, geom)
        for copy, offset in enumerate(self.offsets):
            handle = self.scene.add_mesh_simple(
                f"{self.name}/static{geom}_{copy}",
                vertices=vertices,
                faces=faces,
                color=rgb,
                opacity=self._opacity(alpha),
                position=tuple(self.model.geom_pos[geom] + offset),
                wxyz=tuple(self.model.geom_quat[geom]),
                receive_shadow=True,
            )
            self.static_handles.append(handle)

    def poses(self, datas: Sequence[mujoco.MjData]) -> list[tuple[np.ndarray, np.ndarray]]:
        """(positions, wxyzs) for each group: instance = (copy, geom), copy-major."""
        out = []
        for group in self.groups:
            positions = np.concatenate(
                [
                    data.geom_xpos[group.geoms] + offset
                    for data, offset in zip(datas, self.offsets, strict=True)
                ]
            )
            wxyzs = np.empty((len(positions), 4))
            row = 0
            for data in datas:
                for geom in group.geoms:  # MuJoCo's own conversion: C, no numpy overhead
                    mujoco.mju_mat2Quat(wxyzs[row], data.geom_xmat[geom])
                    row += 1
            out.append((positions, wxyzs))
        return out

    def update(self, datas: Sequence[mujoco.MjData]) -> None:
        """Pose every copy (one `MjData` per copy, after `mj_forward` or `mj_step`)."""
        self.send(self.poses(datas))

    def send(self, poses: list[tuple[np.ndarray, np.ndarray]]) -> None:
        """Send poses computed by `poses` (here, or by a scene built alike)."""
        for group, (positions, wxyzs) in zip(self.groups, poses, strict=True):
            send_poses(group.handle, positions.astype(np.float32), wxyzs.astype(np.float32))

    def set_visible(self, visible: bool) -> None:
        for group in self.groups:
            group.handle.visible = visible
        for handle in self.static_handles:
            handle.visible = visible

    def remove(self) -> None:
        for group in self.groups:
            group.handle.remove()
        for handle in self.static_handles:
            handle.remove()
        self.groups, self.static_handles = [], []

"""Meshes shared by the scenes, as the vertex and face arrays viser takes."""

from __future__ import annotations

import numpy as np


def box(x: float, y: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a box of extents (x, y, z) centred on the origin."""
    import trimesh

    mesh = trimesh.creation.box(extents=(x, y, z))
    return mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32)

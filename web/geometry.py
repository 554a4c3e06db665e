"""Triangle meshes of MuJoCo geoms, in the geom's own frame (metres), for drawing in viser.

Every primitive is meshed here rather than through viser's box/cylinder helpers so that one convention
holds for all of them: MuJoCo's (cylinders and capsules along local z, sizes as half-extents).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

#: Quad strips around a revolved shape; enough for smooth arms at 30 Hz on software WebGL.
_SEGMENTS = 20
_RINGS = 8


def _revolve(rings: list[tuple[float, float]], segments: int = _SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Surface of revolution about z through ``(radius, z)`` rings, closed by pole vertices where radius is 0."""
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    vertices: list[np.ndarray] = []
    for radius, z in rings:
        vertices.append(np.stack([radius * np.cos(angles), radius * np.sin(angles), np.full(segments, z)], axis=1))
    verts = np.concatenate(vertices)
    faces = []
    for r in range(len(rings) - 1):
        a = r * segments + np.arange(segments)
        b = r * segments + (np.arange(segments) + 1) % segments
        c, d = a + segments, b + segments
        faces.append(np.stack([a, b, d], axis=1))
        faces.append(np.stack([a, d, c], axis=1))
    return verts.astype(np.float32), np.concatenate(faces).astype(np.uint32)


def _capped(
    verts: np.ndarray, faces: np.ndarray, z_bottom: float, z_top: float, segments: int = _SEGMENTS
) -> tuple[np.ndarray, np.ndarray]:
    """Close the first and last ring of a revolved surface with centre fans."""
    n = len(verts)
    centres = np.array([[0.0, 0.0, z_bottom], [0.0, 0.0, z_top]], dtype=np.float32)
    ring = np.arange(segments)
    bottom = np.stack([np.full(segments, n), (ring + 1) % segments, ring], axis=1)
    last = n - segments
    top = np.stack([np.full(segments, n + 1), last + ring, last + (ring + 1) % segments], axis=1)
    return np.concatenate([verts, centres]), np.concatenate([faces, bottom, top]).astype(np.uint32)


def box_mesh(half_extents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float32)
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ],
        dtype=np.uint32,
    )
    return corners * np.asarray(half_extents, dtype=np.float32), faces


def sphere_mesh(radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ellipsoid with semi-axes ``radii`` (a sphere when all three are equal)."""
    theta = np.linspace(0.0, np.pi, _RINGS * 2 + 1)[1:-1]
    verts, faces = _revolve([(float(np.sin(t)), float(-np.cos(t))) for t in theta])
    verts, faces = _capped(verts, faces, -1.0, 1.0)
    return verts * np.asarray(radii, dtype=np.float32), faces


def cylinder_mesh(radius: float, half_length: float) -> tuple[np.ndarray, np.ndarray]:
    verts, faces = _revolve([(radius, -half_length), (radius, half_length)])
    return _capped(verts, faces, -half_length, half_length)


def capsule_mesh(radius: float, half_length: float) -> tuple[np.ndarray, np.ndarray]:
    theta = np.linspace(0.0, np.pi / 2, _RINGS + 1)[1:]
    lower = [(radius * float(np.sin(t)), -half_length - radius * float(np.cos(t))) for t in theta]
    upper = [(r, -z) for r, z in reversed(lower)]
    verts, faces = _revolve(lower + upper)
    return _capped(verts, faces, -half_length - radius, half_length + radius)


def _mesh_asset(model: mujoco.MjModel, geom_id: int) -> tuple[np.ndarray, np.ndarray]:
    mesh_id = int(model.geom_dataid[geom_id])
    v0, nv = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    f0, nf = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    return (model.mesh_vert[v0 : v0 + nv].astype(np.float32), model.mesh_face[f0 : f0 + nf].astype(np.uint32))


#: Mesh builder of each drawn geom type, from (model, geom id, size).
_BUILDERS: dict[int, Callable[[mujoco.MjModel, int, np.ndarray], tuple[np.ndarray, np.ndarray]]] = {
    int(mujoco.mjtGeom.mjGEOM_BOX): lambda m, g, size: box_mesh(size),
    int(mujoco.mjtGeom.mjGEOM_SPHERE): lambda m, g, size: sphere_mesh(np.full(3, size[0])),
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): lambda m, g, size: sphere_mesh(size),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): lambda m, g, size: cylinder_mesh(float(size[0]), float(size[1])),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): lambda m, g, size: capsule_mesh(float(size[0]), float(size[1])),
    int(mujoco.mjtGeom.mjGEOM_MESH): lambda m, g, size: _mesh_asset(m, g),
}


def geom_mesh(model: mujoco.MjModel, geom_id: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Mesh of geom ``geom_id`` in its local frame, or None for types not drawn (planes, height fields)."""
    build = _BUILDERS.get(int(model.geom_type[geom_id]))
    return None if build is None else build(model, geom_id, model.geom_size[geom_id])


def geom_rgba(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """RGBA in [0, 1]: the material's colour when the geom has one, else the geom's."""
    mat = int(model.geom_matid[geom_id])
    return np.array(model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[geom_id], dtype=float)


def geom_mesh_in_body(model: mujoco.MjModel, geom_id: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Mesh of geom ``geom_id`` in its body's frame (m): :func:`geom_mesh` moved by the geom's pos/quat."""
    mesh = geom_mesh(model, geom_id)
    if mesh is None:
        return None
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, model.geom_quat[geom_id])
    vertices = mesh[0].astype(float) @ rotation.reshape(3, 3).T + model.geom_pos[geom_id]
    return vertices.astype(np.float32), mesh[1]


def merge_meshes(meshes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """One mesh of all ``meshes`` ((V_i, 3) float32 vertices, (F_i, 3) uint32 faces, one frame): faces of
    each part re-indexed past the vertices before it.

    Raises:
        ValueError: ``meshes`` is empty.
    """
    if not meshes:
        raise ValueError("merge_meshes needs at least one mesh")
    offsets = np.cumsum([0] + [len(vertices) for vertices, _ in meshes[:-1]])
    vertices = np.concatenate([v for v, _ in meshes]).astype(np.float32)
    faces = np.concatenate([f.astype(np.int64) + offset for (_, f), offset in zip(meshes, offsets, strict=True)])
    return vertices, faces.astype(np.uint32)

"""Geom meshes: closed, outward-facing (positive signed volume close to the analytic volume), right extents."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from web.geometry import (
    box_mesh,
    capsule_mesh,
    cylinder_mesh,
    geom_mesh,
    geom_mesh_in_body,
    merge_meshes,
    sphere_mesh,
)


def signed_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = (verts[faces[:, i]].astype(float) for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def is_closed(faces: np.ndarray) -> bool:
    """Every edge is used exactly once in each direction (a closed, consistently wound surface)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    forward = {tuple(e) for e in edges}
    return len(forward) == len(edges) and all((b, a) in forward for a, b in forward)


size = st.floats(0.005, 0.5)


@settings(max_examples=25, deadline=None)
@given(size, size, size)
def test_box_is_exact(a, b, c):
    verts, faces = box_mesh(np.array([a, b, c]))
    assert is_closed(faces)
    assert signed_volume(verts, faces) == pytest.approx(8 * a * b * c, rel=1e-4)
    assert np.allclose(verts.max(axis=0), [a, b, c], rtol=1e-6)


@settings(max_examples=25, deadline=None)
@given(size, size)
def test_cylinder_and_capsule_volumes_and_extents(r, h):
    verts, faces = cylinder_mesh(r, h)
    assert is_closed(faces)
    # A 20-gon prism holds sin(2π/20)·20/(2π) ≈ 98.4 % of the circle's area.
    assert signed_volume(verts, faces) == pytest.approx(math.pi * r * r * 2 * h, rel=0.03)
    verts, faces = capsule_mesh(r, h)
    assert is_closed(faces)
    expected = math.pi * r * r * 2 * h + 4 / 3 * math.pi * r**3
    assert signed_volume(verts, faces) == pytest.approx(expected, rel=0.05)
    assert verts[:, 2].max() == pytest.approx(h + r, rel=1e-5)
    assert verts[:, 2].min() == pytest.approx(-h - r, rel=1e-5)


def test_ellipsoid_volume():
    radii = np.array([0.03, 0.05, 0.02])
    verts, faces = sphere_mesh(radii)
    assert is_closed(faces)
    assert signed_volume(verts, faces) == pytest.approx(4 / 3 * math.pi * radii.prod(), rel=0.05)


def test_geom_mesh_follows_the_model_sizes_and_skips_planes():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><geom type='plane' size='1 1 .1'/><geom type='box' size='.1 .2 .3'/>"
        "<geom type='capsule' size='.02 .1'/></worldbody></mujoco>"
    )
    assert geom_mesh(model, 0) is None
    verts, _ = geom_mesh(model, 1)
    assert np.allclose(verts.max(axis=0), [0.1, 0.2, 0.3])
    verts, _ = geom_mesh(model, 2)
    assert verts[:, 2].max() == pytest.approx(0.12, rel=1e-5)


def test_a_geom_mesh_in_its_body_frame_lands_where_mujoco_puts_the_geom():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body pos='.3 -.2 .5' euler='20 -35 60'>"
        "<geom type='box' size='.01 .02 .03' pos='.05 .01 -.02' euler='10 70 -40'/>"
        "<geom type='capsule' size='.01 .04' pos='-.03 .02 .01' euler='-80 15 5'/></body></worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    body_rotation = data.xmat[1].reshape(3, 3)
    for g in range(model.ngeom):
        local, faces = geom_mesh(model, g)
        in_body, body_faces = geom_mesh_in_body(model, g)
        world_from_body = in_body.astype(float) @ body_rotation.T + data.xpos[1]
        world_from_geom = local.astype(float) @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        assert np.allclose(world_from_body, world_from_geom, atol=1e-6)
        assert np.array_equal(body_faces, faces)


@given(st.lists(st.integers(1, 6), min_size=1, max_size=5), st.randoms(use_true_random=False))
def test_merged_meshes_keep_every_triangle(sizes, rnd):
    rng = np.random.default_rng(rnd.randrange(2**32))
    meshes = [
        (rng.normal(size=(n + 2, 3)).astype(np.float32), rng.integers(0, n + 2, size=(n, 3)).astype(np.uint32))
        for n in sizes
    ]
    vertices, faces = merge_meshes(meshes)
    assert vertices.dtype == np.float32 and faces.dtype == np.uint32
    merged_triangles = vertices[faces]
    expected = np.concatenate([v[f] for v, f in meshes])
    assert np.array_equal(merged_triangles, expected)


def test_merging_nothing_is_an_error():
    with pytest.raises(ValueError, match="at least one mesh"):
        merge_meshes([])

"""Geom meshes: closed, outward-facing (positive signed volume close to the analytic volume), right extents."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from web.geometry import box_mesh, capsule_mesh, cylinder_mesh, geom_mesh, sphere_mesh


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

"""The scene mapping of a real cell: one frame per moving body, transparent sleeve, line tube, force arrow."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import viser
from hypothesis import given
from hypothesis import strategies as st

from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS
from sim.episode import Command, Episode
from web.geometry import geom_mesh
from web.scene import (
    ARROW_M_PER_DECADE,
    ARROW_MAX_M,
    SLEEVE_OPACITY,
    CellFrame,
    CellScene,
    arrow_vector_m,
    entrance_to_world,
)


@pytest.fixture(scope="module")
def episode():
    return Episode(get_line("A"), PAPER_CONDITIONS[1], seed=0)


@pytest.fixture
def server():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


def frame_of(episode: Episode, obs) -> CellFrame:
    return CellFrame.capture(
        episode.data,
        episode.line_vertices_m(),
        obs.wrench,
        insertion_depth_m=obs.insertion_depth_m,
        sleeve_length_m=obs.sleeve_length_m,
        contact_label="7",
        time_s=obs.time_s,
        tip_pos_m=obs.tip_pos_m,
        line_offset_m=obs.line_offset_m,
        commanded_tip_m=obs.tip_pos_m + np.array([0.001, 0.0, 0.0]),
        sleeve_roll_rad=obs.sleeve_roll_rad,
    )


def test_every_moving_body_with_geoms_gets_one_frame_and_the_sleeve_is_one_transparent_mesh(server, episode):
    model = episode.model
    scene = CellScene(server.scene, model)
    drawn = [
        g
        for g in range(model.ngeom)
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE and model.geom_group[g] < 3 and model.geom_rgba[g][3] > 0
    ]
    assert set(scene._frames) == {int(model.geom_bodyid[g]) for g in drawn} - {0}
    assert scene._sleeve_bodies, "the sleeve geoms were not recognised"
    meshes = {name: h for name, h in server.scene._handle_from_node_name.items() if isinstance(h, viser.MeshHandle)}
    sleeve_body = scene._sleeve_bodies[0]
    sleeve_meshes = [h for name, h in meshes.items() if name.startswith(f"/cell/b{sleeve_body}/")]
    staves = [g for g in drawn if int(model.geom_bodyid[g]) == sleeve_body]
    assert len(staves) > 1 and len(sleeve_meshes) == 1, "the sleeve's staves are merged into one mesh"
    assert sleeve_meshes[0].opacity == SLEEVE_OPACITY
    # Nothing drawn is lost in the merge: every geom's triangles are in its body's meshes.
    assert sum(len(h.faces) for h in meshes.values()) == sum(len(geom_mesh(model, g)[1]) for g in drawn)


def test_update_moves_bodies_line_and_arrow(server, episode):
    obs = episode.reset(seed=0)
    scene = CellScene(server.scene, episode.model)
    for _ in range(50):
        obs = episode.step(Command(line_offset_m=(0.002, 0.0, 0.0)))
    frame = frame_of(episode, obs)
    scene.update(frame)
    body = next(iter(scene._frames))
    assert np.allclose(scene._frames[body].position, episode.data.xpos[body], atol=1e-6)
    assert np.allclose(scene._line.points, episode.line_vertices_m(), atol=1e-6)
    start, end = np.asarray(scene._arrow.points)[0]
    vertices = episode.line_vertices_m()
    tip = vertices[int(np.argmin(np.linalg.norm(vertices - episode.data.xpos[scene._sleeve_bodies[0]], axis=1)))]
    assert np.allclose(start, tip, atol=1e-5), "the force arrow starts at the line end nearer the sleeve"
    assert np.allclose(end - start, arrow_vector_m(obs.wrench), atol=1e-5)
    remaining_mm = (obs.sleeve_length_m - obs.insertion_depth_m) * 1e3
    assert f"{remaining_mm:.1f} mm" in scene._distance.text
    assert f"t = {obs.time_s:.2f} s" in scene._distance.text, "the overlay shows the frame's (episode) time"
    expected = entrance_to_world(frame.commanded_tip_m, obs.sleeve_roll_rad)
    assert np.allclose(scene._commanded.position, expected, atol=1e-6)


@given(st.lists(st.floats(-1e4, 1e4), min_size=3, max_size=3))
def test_force_arrow_is_along_the_force_and_logarithmic_in_its_length(force):
    force = np.array(force)
    arrow = arrow_vector_m(force)
    magnitude = np.linalg.norm(force)
    length = np.linalg.norm(arrow)
    assert length <= ARROW_MAX_M + 1e-12
    if magnitude > 1e-9:
        assert np.isclose(length, min(ARROW_M_PER_DECADE * np.log10(1 + magnitude), ARROW_MAX_M), rtol=1e-9, atol=1e-12)
        if length > 0:
            assert np.dot(arrow, force) > 0, "the arrow points along the force"
    ten, hundred = (np.linalg.norm(arrow_vector_m(np.array([f, 0.0, 0.0]))) for f in (10.0, 100.0))
    assert hundred > ten, "a larger force draws a longer arrow"


@given(st.floats(-0.5, 0.5), st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3))
def test_entrance_frame_roll_preserves_distances_and_the_x_axis(roll, point):
    world = entrance_to_world(np.array(point), roll)
    assert np.isclose(np.linalg.norm(world), np.linalg.norm(point), atol=1e-12)
    assert world[0] == point[0]


def test_the_live_cell_can_be_hidden_and_shown(server, episode):
    scene = CellScene(server.scene, episode.model)
    scene.visible = False
    assert not scene.visible
    scene.visible = True
    assert scene.visible


def test_remove_deletes_the_cell(server, episode):
    scene = CellScene(server.scene, episode.model)
    scene.remove()
    assert not any(name.startswith("/cell/") for name in server.scene._handle_from_node_name)

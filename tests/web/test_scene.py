"""The scene mapping of a real cell: one frame per moving body, transparent sleeve, line tube, force arrow."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import viser

from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS
from sim.episode import Command, Episode
from web.scene import ARROW_M_PER_N, SLEEVE_OPACITY, CellFrame, CellScene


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
    )


def test_every_moving_body_with_geoms_gets_one_frame_and_the_sleeve_is_transparent(server, episode):
    model = episode.model
    scene = CellScene(server.scene, model)
    drawn_bodies = {
        int(model.geom_bodyid[g])
        for g in range(model.ngeom)
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE and model.geom_group[g] < 3 and model.geom_rgba[g][3] > 0
    } - {0}
    assert set(scene._frames) == drawn_bodies
    assert scene._sleeve_bodies, "the sleeve geoms were not recognised"
    sleeve_meshes = [
        h
        for name, h in server.scene._handle_from_node_name.items()
        if name.startswith(f"/cell/b{scene._sleeve_bodies[0]}/g")
    ]
    assert sleeve_meshes and all(h.opacity == SLEEVE_OPACITY for h in sleeve_meshes)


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
    assert np.allclose(end - start, obs.wrench[:3] * ARROW_M_PER_N, atol=1e-5)
    remaining_mm = (obs.sleeve_length_m - obs.insertion_depth_m) * 1e3
    assert f"{remaining_mm:.1f} mm" in scene._distance.text


def test_remove_deletes_the_cell(server, episode):
    scene = CellScene(server.scene, episode.model)
    scene.remove()
    assert not any(name.startswith("/cell/") for name in server.scene._handle_from_node_name)

"""The assembled cell: every catalog line builds and settles; F/T signs; wrench separability; A vs B."""

import math

import numpy as np
import pytest

from sim.catalog import builtin_lines, get_line
from sim.cell import CellConfig, build_cell
from sim.conditions import InitialCondition
from sim.episode import Command, Episode
from sim.errors import InvalidParameterError
from sim.line_type import LineType

#: No event may end these probing pushes.
NO_STOP = CellConfig(force_limit_N=float("inf"), stall_time_s=float("inf"))


@pytest.mark.parametrize("line", list(builtin_lines().values()), ids=lambda line_type: line_type.name)
def test_every_catalog_line_builds_and_settles(line):
    ep = Episode(line, InitialCondition(x_offset_mm=2.0, z_offset_mm=-1.0, sleeve_roll_deg=2.0))
    obs = ep.reset()
    assert obs.event is None and not ep.done
    # Settled where the condition says: tip in the entrance plane, offset from the axis, sleeve rolled —
    # to within what the arms can hold: one 0.044° encoder count is ~0.5 mm at the shoulder's lever, plus the
    # seal-friction deadband (~0.3 mm laterally).
    assert obs.tip_pos_m == pytest.approx([0.002, 0.0, -0.001], abs=0.001)
    assert obs.sleeve_roll_rad == pytest.approx(math.radians(2.0), abs=math.radians(0.15))
    # Tared, no contact yet: what is left is the arm hunting within an encoder count under the line's weight.
    weight_N = line.linear_density_kg_m * ep.cell.disc.length_m * 9.81
    assert np.all(np.abs(obs.wrench[:3]) < 0.3 + 0.25 * weight_N)
    # At rest: arm joints barely move (they may hunt within an encoder count) and so do the line vertices.
    assert np.abs(ep.data.qvel[:12]).max() < 0.1
    dofs = [
        ep.model.body_dofadr[ep.model.body(f"line_{i}").id] + k
        for i in range(ep.cell.disc.n_vertices)
        for k in range(3)
    ]
    assert np.abs(ep.data.qvel[dofs]).max() < 0.05  # ~0.1 mm of residual vibration at the line's first mode
    assert ep.model.nu == 12 and ep.model.opt.timestep == 0.001
    names = {ep.model.body(i).name for i in range(ep.model.nbody)}
    assert {"left/gripper", "right/gripper", "right/sleeve", "left/link6", "right/link1"} <= names


def test_cell_structure_matches_the_paper():
    cell = build_cell(get_line("A"), InitialCondition())
    model = cell.model
    for prefix in ("left/", "right/"):
        hinges = [model.joint(f"{prefix}j{i}") for i in range(1, 7)]
        assert all(model.jnt_type[j.id] == 3 for j in hinges)  # mjJNT_HINGE
        for i in range(1, 7):
            act = model.actuator(f"{prefix}j{i}_valve").id
            assert model.actuator_dyntype[act] == 3  # mjDYN_FILTEREXACT: the servo-valve lag
    # The sleeve bore: inner radius = line radius + half the clearance.
    line = cell.line
    assert line.sleeve_inner_radius_m == pytest.approx(line.radius_m + 0.0005)


def test_line_that_cannot_be_discretised_names_the_diameter():
    thick = LineType("thick", 40.0, 100.0, 2.0, 0.3, 1.0, 80.0)
    with pytest.raises(InvalidParameterError) as err:
        Episode(thick, InitialCondition(), config=CellConfig(line_outside_length_m=0.001))
    assert err.value.field == "outer_diameter_mm"


@pytest.mark.parametrize(
    "field, value",
    [
        ("timestep_s", 0.0),
        ("timestep_s", 0.01),
        ("force_limit_N", -1.0),
        ("stall_time_s", float("nan")),
        ("max_offset_m", float("inf")),
        ("max_line_vertices", 3),
    ],
)
def test_bad_cell_config_names_the_field(field, value):
    with pytest.raises(InvalidParameterError) as err:
        CellConfig(**{field: value})
    assert err.value.field == field


def _press(line_name, offset_m, depth_m=0.02):
    """Insert aligned to ``depth_m``, then hold and press the line centre by ``offset_m``; mean wrench."""
    ep = Episode(get_line(line_name), InitialCondition(), config=NO_STOP)
    obs = ep.reset()
    while obs.insertion_depth_m < depth_m:
        obs = ep.step(Command())
    hold = Command(line_offset_m=offset_m, advance=False)
    for _ in range(700):
        obs = ep.step(hold)
    wrenches = [ep.step(hold).wrench for _ in range(300)]
    assert ep.last_event is None
    return np.mean(wrenches, axis=0)


def test_ft_signs_for_lateral_and_vertical_presses():
    fx = _press("A", (0.003, 0.0, 0.0))
    fz = _press("A", (0.0, 0.0, 0.003))
    # Tip pressed into the +x wall: the sleeve pushes the line towards -x (Fx < 0); the tip lies in -y of
    # the clamp, so Mz = L·Fx < 0. Pressed up: Fz < 0 and Mx = -L·Fz > 0.
    assert fx[0] < -2.0 and fx[5] < -0.2
    assert fz[2] < -2.0 and fz[3] > 0.2
    # Separable: each press shows mainly on its own pair of channels.
    assert abs(fx[2]) < 0.3 * abs(fx[0]) and abs(fx[3]) < 0.3 * abs(fx[5])
    assert abs(fz[0]) < 0.3 * abs(fz[2]) and abs(fz[5]) < 0.3 * abs(fz[3])
    opposite = _press("A", (-0.003, 0.0, 0.0))
    assert opposite[0] > 2.0 and opposite[5] > 0.2


def test_type_b_forces_are_clearly_smaller_than_type_a():
    a = _press("A", (0.003, 0.0, 0.0))
    b = _press("B", (0.003, 0.0, 0.0))
    assert abs(b[0]) < 0.7 * abs(a[0])
    assert abs(b[5]) < 0.7 * abs(a[5])

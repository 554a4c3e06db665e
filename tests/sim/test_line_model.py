"""The line as a flexcomp rod: Young's modulus from EI, discretisation limits, bending stiffness."""

import math

import mujoco
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.catalog import builtin_lines, get_line
from sim.errors import InvalidParameterError
from sim.line_model import SPACING_MARGIN, discretise, flexcomp_mjcf, second_moment_m4, young_modulus_pa
from sim.line_type import LineType


@settings(max_examples=100, deadline=None)
@given(d_mm=st.floats(5.0, 40.0), ei=st.floats(0.05, 2000.0))
def test_young_modulus_reproduces_bending_stiffness(d_mm, ei):
    line = LineType("x", d_mm, ei, 0.5, 0.3, 1.0, max(2 * d_mm, 20.0))
    e = young_modulus_pa(line)
    assert math.isclose(e * math.pi * (d_mm / 1000) ** 4 / 64, ei, rel_tol=1e-12)
    assert math.isclose(second_moment_m4(d_mm / 1000), math.pi * (d_mm / 2000) ** 4 / 4, rel_tol=1e-12)


def test_type_a_and_b_moduli():
    assert young_modulus_pa(get_line("A")) == pytest.approx(2.33e9, rel=0.01)
    assert young_modulus_pa(get_line("B")) == pytest.approx(1.33e9, rel=0.01)


@pytest.mark.parametrize("line", list(builtin_lines().values()), ids=lambda line_type: line_type.name)
def test_every_catalog_line_discretises_with_spacing_above_diameter(line):
    disc = discretise(line, line.sleeve_length_m + 0.10, 10)
    assert disc.spacing_m > SPACING_MARGIN * line.outer_diameter_mm / 1000 * 0.999
    assert 4 <= disc.n_vertices <= 10
    assert math.isclose(disc.spacing_m * (disc.n_vertices - 1), disc.length_m)


def test_too_thick_line_names_outer_diameter():
    with pytest.raises(InvalidParameterError) as err:
        discretise(get_line("A"), 0.05, 10)
    assert err.value.field == "outer_diameter_mm"
    assert "allowed" in str(err.value)


def test_clamped_rod_bends_like_euler_bernoulli_cantilever():
    line = get_line("A")
    disc = discretise(line, 0.18, 10)
    rod = flexcomp_mjcf(line, disc, (0.0, 0.18, 0.0), damping_s=0.002, timestep_s=0.001)
    rod = rod.replace("<edge", f'<pin id="{disc.n_vertices - 2} {disc.n_vertices - 1}"/><edge')
    xml = (
        f'<mujoco><option timestep="0.001" integrator="discrete" solver="Newton" gravity="0 0 0"/>'
        f"<worldbody>{rod}</worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    force = 2.0
    data.xfrc_applied[model.body("line_0").id, 0] = force
    for _ in range(3000):
        mujoco.mj_step(model, data)
    v = data.flexvert_xpos
    length = v[disc.n_vertices - 2, 1] - v[0, 1]
    theory = force * length**3 / (3 * line.bending_stiffness_Nm2)
    # Discrete elastic rod with 8 free edges: within 25 % of the continuum cantilever, and stiffer lines bend less.
    assert v[0, 0] == pytest.approx(theory, rel=0.25)

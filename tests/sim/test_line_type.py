"""LineType validation and JSON round trip: errors name the field and the allowed range."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.catalog import builtin_lines, get_line
from sim.errors import InvalidParameterError, SimError
from sim.line_type import FIELD_RANGES, LineType

GOOD = dict(
    name="T",
    outer_diameter_mm=16.0,
    bending_stiffness_Nm2=7.0,
    linear_density_kg_m=0.6,
    friction=0.3,
    clearance_mm=1.0,
    sleeve_length_mm=70.0,
)


def test_builtins_have_paper_lines_and_sixteen_kinds():
    lines = builtin_lines()
    assert len(lines) == 18
    a, b = lines["A"], lines["B"]
    assert (a.outer_diameter_mm, b.outer_diameter_mm) == (18.0, 14.0)
    assert a.clearance_mm == b.clearance_mm == 1.0
    # B is thinner and much less stiff than A, as real conductors are.
    assert b.bending_stiffness_Nm2 < 0.5 * a.bending_stiffness_Nm2
    others = [line for name, line in lines.items() if name not in ("A", "B")]
    assert all(10.0 <= line.outer_diameter_mm <= 30.0 for line in others)


def test_catalog_stiffness_grows_roughly_with_d4():
    covered = sorted(
        (lt for lt in builtin_lines().values() if lt.name.startswith(("OC", "OE"))),
        key=lambda lt: lt.outer_diameter_mm,
    )
    slope = math.log(covered[-1].bending_stiffness_Nm2 / covered[0].bending_stiffness_Nm2) / math.log(
        covered[-1].outer_diameter_mm / covered[0].outer_diameter_mm
    )
    assert 3.5 < slope < 4.5


def test_json_round_trip_has_exactly_the_fields():
    line = LineType.from_dict(GOOD)
    data = json.loads(line.to_json())
    assert set(data) == set(GOOD)
    assert LineType.from_dict(data) == line


@pytest.mark.parametrize("field", sorted(FIELD_RANGES))
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -1.0, 0.0, 1e6, "12", None, True])
def test_bad_values_name_the_field_and_range(field, value):
    data = dict(GOOD, **{field: value})
    if field == "friction" and value == 0.0:
        assert LineType.from_dict(data).friction == 0.0  # frictionless is allowed
        return
    with pytest.raises(InvalidParameterError) as err:
        LineType.from_dict(data)
    assert err.value.field == field
    assert field in str(err.value) and "allowed" in str(err.value)


def test_missing_and_unknown_keys_are_named():
    with pytest.raises(InvalidParameterError, match="clearance_mm: is missing"):
        LineType.from_dict({k: v for k, v in GOOD.items() if k != "clearance_mm"})
    with pytest.raises(InvalidParameterError, match="colour"):
        LineType.from_dict(dict(GOOD, colour="red"))


def test_malformed_json_is_a_clear_error():
    with pytest.raises(InvalidParameterError, match="malformed JSON at line 1"):
        LineType.from_json("{not json")
    with pytest.raises(InvalidParameterError, match="must be a JSON object"):
        LineType.from_json("[1, 2]")


def test_short_sleeve_and_oversized_clearance_are_infeasible():
    with pytest.raises(InvalidParameterError, match="sleeve_length_mm"):
        LineType.from_dict(dict(GOOD, outer_diameter_mm=30.0, sleeve_length_mm=40.0))
    with pytest.raises(InvalidParameterError, match="clearance_mm"):
        LineType.from_dict(dict(GOOD, outer_diameter_mm=6.0, clearance_mm=3.5))


def test_get_line_by_name_file_and_error(tmp_path):
    assert get_line("A").outer_diameter_mm == 18.0
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(GOOD))
    assert get_line(str(path)).name == "T"
    with pytest.raises(SimError, match="neither a built-in line"):
        get_line("Z")


@given(d=st.floats(5.0, 40.0), clearance=st.floats(0.01, 2.4), ei=st.floats(0.05, 2000.0))
def test_every_in_range_line_validates_and_derives_si(d, clearance, ei):
    line = LineType.from_dict(
        dict(
            GOOD,
            outer_diameter_mm=d,
            clearance_mm=clearance,
            bending_stiffness_Nm2=ei,
            sleeve_length_mm=max(20.0, 2 * d),
        )
    )
    assert line.sleeve_inner_radius_m > line.radius_m
    assert math.isclose(2 * (line.sleeve_inner_radius_m - line.radius_m) * 1000, clearance, rel_tol=1e-9)

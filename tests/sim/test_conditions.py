"""Initial conditions: the paper's three and custom JSON ones."""

from __future__ import annotations

import pytest

from sim.conditions import CONDITION_LIMITS, PAPER_CONDITIONS, InitialCondition, get_condition
from sim.errors import InvalidParameterError


def test_paper_conditions_are_lateral_roll_and_combined():
    c1, c2, c3 = (PAPER_CONDITIONS[k] for k in (1, 2, 3))
    assert c1.x_offset_mm != 0 and c1.z_offset_mm == 0 and c1.sleeve_roll_deg == 0
    assert c2.sleeve_roll_deg != 0
    assert c3.sleeve_roll_deg != 0 and (c3.x_offset_mm != 0 or c3.z_offset_mm != 0)


def test_custom_json_and_file(tmp_path):
    cond = InitialCondition.from_json('{"x_offset_mm": 1.5, "sleeve_roll_deg": -2}')
    assert cond == InitialCondition(1.5, 0.0, -2.0)
    path = tmp_path / "c.json"
    path.write_text('{"x_offset_mm": 0, "z_offset_mm": 2, "sleeve_roll_deg": 0}')
    assert get_condition(str(path)).z_offset_mm == 2.0
    assert get_condition("2") == PAPER_CONDITIONS[2]


@pytest.mark.parametrize("field", sorted(CONDITION_LIMITS))
def test_out_of_range_names_field(field):
    with pytest.raises(InvalidParameterError) as err:
        InitialCondition.from_dict({field: CONDITION_LIMITS[field] * 2})
    assert err.value.field == field and "allowed" in str(err.value)


@pytest.mark.parametrize(
    "text,field",
    [
        ("{", "json"),
        ('{"x_offset_mm": "a"}', "x_offset_mm"),
        ('{"yaw_deg": 1}', "yaw_deg"),
        ('{"z_offset_mm": NaN}', "z_offset_mm"),
    ],
)
def test_bad_condition_json(text, field):
    with pytest.raises(InvalidParameterError) as err:
        InitialCondition.from_json(text)
    assert err.value.field == field


def test_unknown_paper_condition():
    with pytest.raises(InvalidParameterError, match="allowed: 1, 2, 3"):
        get_condition(4)

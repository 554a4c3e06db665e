"""sim.buildability: a line type the arms cannot reach, or whose tip would not start at the sleeve entrance
(it sags too much to settle), is refused by a pure check naming the fields and the range that works, and the
check agrees with building and settling the real cell."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from sim.buildability import check_buildable, clamp_geometry, max_reachable_sag_m
from sim.catalog import builtin_lines
from sim.cell import SAG_FIELDS, START_TOLERANCE_M, CellConfig, build_cell, max_start_sag_m, start_error_m
from sim.conditions import PAPER_CONDITIONS, InitialCondition
from sim.episode import Command, Episode
from sim.errors import InvalidParameterError
from sim.line_type import FIELD_RANGES, LineType

A = builtin_lines()["A"]


def line(**changes) -> LineType:
    return LineType(**dict(A.to_dict(), name="t", **changes))


def line_with_sag(sag_m: float) -> LineType:
    """Type A on a 400 mm sleeve with EI chosen so the rod sags ``sag_m``."""
    long = line(sleeve_length_mm=400.0)
    _, sag = clamp_geometry(long, CellConfig())
    return line(sleeve_length_mm=400.0, bending_stiffness_Nm2=long.bending_stiffness_Nm2 * sag / sag_m)


def test_every_builtin_line_is_buildable():
    for builtin in builtin_lines().values():
        check_buildable(builtin)


@pytest.mark.parametrize(
    "changes",
    [
        {"bending_stiffness_Nm2": 0.05, "sleeve_length_mm": 400.0},  # the QA report's minimal unreachable case
        {
            "outer_diameter_mm": 5.0,
            "bending_stiffness_Nm2": 0.05,
            "linear_density_kg_m": 5.0,
            "friction": 1.5,
            "clearance_mm": 2.4999,
            "sleeve_length_mm": 400.0,
        },
        # QA F7: reachable, but sagging 129 mm; the old rule let them through to an "escaped" at 0.00 s.
        {"outer_diameter_mm": 40.0, "bending_stiffness_Nm2": 0.05, "linear_density_kg_m": 5.0},
        {"outer_diameter_mm": 5.0, "bending_stiffness_Nm2": 0.05, "linear_density_kg_m": 5.0},
    ],
)
def test_a_line_that_sags_too_much_is_refused_naming_the_fields_and_the_working_range(changes):
    with pytest.raises(InvalidParameterError) as caught:
        check_buildable(line(**changes))
    error = caught.value
    assert error.field == "sleeve_length_mm"
    assert all(name in str(error) for name in SAG_FIELDS)
    assert error.allowed and re.search(r"\w+ [<>]= [0-9.]+", error.allowed)


def test_the_suggested_values_are_buildable():
    bad = line(bending_stiffness_Nm2=1.0, sleeve_length_mm=400.0)  # 115 mm of sag; every field can fix it
    with pytest.raises(InvalidParameterError) as caught:
        check_buildable(bad)
    suggested = dict(re.findall(r"(\w+) [<>]= ([0-9.]+)", caught.value.allowed or ""))
    assert set(suggested) == set(SAG_FIELDS)
    for name, value in suggested.items():
        check_buildable(LineType(**dict(bad.to_dict(), **{name: float(value)})))


def test_no_sleeve_length_below_the_lines_minimum_is_suggested():
    thick = line(outer_diameter_mm=40.0, bending_stiffness_Nm2=0.05, linear_density_kg_m=5.0)
    with pytest.raises(InvalidParameterError) as caught:
        check_buildable(thick)
    assert "sleeve_length_mm <=" not in (caught.value.allowed or "")  # 80 mm is this diameter's shortest sleeve


def test_the_start_pose_rule_is_stricter_than_the_arms_reach():
    # Even with an endless settle, the shape term alone caps the sag far below what the arm reaches, and
    # the full cell's IK solves at the start-pose limit for the worst corner.
    assert max_start_sag_m(CellConfig(settle_s=math.inf)) < max_reachable_sag_m()
    inside = line_with_sag(0.99 * max_start_sag_m(CellConfig()))
    check_buildable(inside)
    worst = InitialCondition(x_offset_mm=6.0, z_offset_mm=6.0, sleeve_roll_deg=10.0)
    for condition in [*PAPER_CONDITIONS.values(), worst]:
        build_cell(inside, condition)


def test_build_cell_refuses_a_line_that_would_not_start_at_the_entrance():
    soft = line(outer_diameter_mm=40.0, bending_stiffness_Nm2=0.05, linear_density_kg_m=5.0)
    with pytest.raises(InvalidParameterError, match="would not start at the sleeve entrance") as caught:
        Episode(soft, PAPER_CONDITIONS[2])
    assert caught.value.field == "sleeve_length_mm"


def _sag_deviation_m(line_type: LineType, condition: InitialCondition) -> float:
    """Largest distance, m, between the settled tip of ``line_type`` and that of a stiff line of the same
    weight (largest EI), from the start of the episode through 0.3 s of holding still.

    The stiff twin takes out what the arms alone do: one encoder count at the shoulder is ~0.5 mm at the tip,
    the IK pose rounds to different counts for different lines, and a heavy line's arm is still creeping.
    """

    def tip_path(variant: LineType) -> np.ndarray:
        episode = Episode(variant, condition)
        first = episode.reset()
        assert first.event is None
        hold = Command(sleeve_roll_rad=math.radians(condition.sleeve_roll_deg), advance=False)
        return np.array([first.tip_pos_m] + [episode.step(hold).tip_pos_m for _ in range(300)])

    stiff = LineType(**dict(line_type.to_dict(), bending_stiffness_Nm2=FIELD_RANGES["bending_stiffness_Nm2"][1]))
    return float(np.linalg.norm(tip_path(line_type) - tip_path(stiff), axis=1).max())


def test_the_sag_limit_is_where_the_settled_tip_stops_starting_at_the_entrance(monkeypatch):
    limit = max_start_sag_m(CellConfig())
    short = line(sleeve_length_mm=80.0)

    def with_sag(sag_m: float) -> LineType:
        _, sag = clamp_geometry(short, CellConfig())
        return line(sleeve_length_mm=80.0, bending_stiffness_Nm2=short.bending_stiffness_Nm2 * sag / sag_m)

    # Measured (A on 80 mm, condition 1): 0.75 mm at 0.95 x the limit, 3.4 mm at 3 x.
    assert _sag_deviation_m(with_sag(0.95 * limit), PAPER_CONDITIONS[1]) < 1.5e-3
    monkeypatch.setattr("sim.cell.check_start_pose", lambda *args: None)  # past the limit, the rule off
    assert _sag_deviation_m(with_sag(3.0 * limit), PAPER_CONDITIONS[1]) > 2.5e-3


def test_the_start_error_model():
    default = CellConfig()
    limit = max_start_sag_m(default)
    assert 2.5e-3 < limit < 4e-3  # measured: the tip swings <= 0.45 mm after the settle up to 3 mm of sag
    assert start_error_m(limit, default) <= START_TOLERANCE_M < start_error_m(1.001 * limit, default)
    # More settling or more damping lets a softer line settle; none at all leaves the whole sag as swing.
    assert max_start_sag_m(CellConfig(settle_s=1.5)) > limit
    assert max_start_sag_m(CellConfig(line_damping_s=0.004)) > limit
    assert max_start_sag_m(CellConfig(line_damping_s=0.0)) == pytest.approx(START_TOLERANCE_M, rel=0.01)


@given(st.floats(1e-6, 1.0), st.floats(1.0001, 10.0))
def test_the_start_error_grows_with_the_sag(sag_m, factor):
    assert start_error_m(sag_m * factor, CellConfig()) > start_error_m(sag_m, CellConfig())


@st.composite
def line_types(draw: st.DrawFn) -> LineType:
    """Any valid line type, its sag spread evenly in log scale from 10 µm to 1 m (EI drawn through it)."""
    diameter = draw(st.floats(5.0, 40.0))
    density = min(max(10 ** draw(st.floats(math.log10(0.02), math.log10(5.0))), 0.02), 5.0)
    sleeve = draw(st.floats(max(2.0 * diameter, 20.0), 400.0))
    length = sleeve / 1000.0 + CellConfig().line_outside_length_m
    sag = 10 ** draw(st.floats(-5.0, 0.0))
    stiffness = density * 9.81 * length**4 / (8.0 * sag)
    low, high, _ = FIELD_RANGES["bending_stiffness_Nm2"]
    return LineType(
        name="h",
        outer_diameter_mm=diameter,
        bending_stiffness_Nm2=min(max(stiffness, low), high),
        linear_density_kg_m=density,
        friction=0.3,
        clearance_mm=draw(st.floats(0.5, 2.0)),
        sleeve_length_mm=sleeve,
    )


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(line_types(), st.sampled_from(sorted(PAPER_CONDITIONS)))
def test_every_line_the_check_accepts_starts_at_the_entrance_and_stays(line_type, case):
    try:
        check_buildable(line_type)
    except InvalidParameterError:
        assume(False)
    # Measured up to 1.6 mm near the limit (the arms' own spread between two lines is about 1 mm); a line the
    # old rule let through (sag up to 640 mm) swings by tens of mm.
    assert _sag_deviation_m(line_type, PAPER_CONDITIONS[case]) < 3e-3


def test_a_clearance_below_what_the_contact_resolves_is_refused():
    with pytest.raises(InvalidParameterError) as caught:
        check_buildable(line(clearance_mm=1e-9))
    assert caught.value.field == "clearance_mm" and caught.value.allowed == "[0.01, 9) mm"
    check_buildable(line(clearance_mm=0.01))

"""Force scale between line types and its calibration (learning/fuzzy/scale.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learning.errors import InvalidInputError
from learning.fuzzy import calibrate_scale, force_scale
from tests.learning.fuzzy_data import synthetic_probe

TYPE_A = {
    "name": "A",
    "outer_diameter_mm": 18.0,
    "bending_stiffness_Nm2": 12.0,
    "linear_density_kg_m": 0.75,
    "friction": 0.3,
    "clearance_mm": 1.0,
    "sleeve_length_mm": 80.0,
}
TYPE_B = {
    "name": "B",
    "outer_diameter_mm": 14.0,
    "bending_stiffness_Nm2": 2.5,
    "linear_density_kg_m": 0.45,
    "friction": 0.3,
    "clearance_mm": 1.0,
    "sleeve_length_mm": 70.0,
}

lines = st.builds(
    lambda ei, c: dict(TYPE_A, bending_stiffness_Nm2=ei, clearance_mm=c), st.floats(0.05, 2000.0), st.floats(0.05, 5.0)
)


@pytest.fixture(scope="module")
def measured():
    return synthetic_probe(100, rng=31)


def test_paper_lines_scale_with_bending_stiffness():
    assert force_scale(TYPE_A, TYPE_B) == pytest.approx(2.5 / 12.0)
    assert force_scale(TYPE_B, TYPE_A) == pytest.approx(12.0 / 2.5)
    assert force_scale(TYPE_A, TYPE_A) == 1.0


def test_the_catalogue_line_types_work_as_given():
    from sim.catalog import builtin_lines

    catalogue = builtin_lines()
    a = catalogue["A"].to_dict()
    for line in catalogue.values():
        scale = force_scale(a, line.to_dict())
        assert scale == pytest.approx(line.bending_stiffness_Nm2 / 12.0)


@settings(max_examples=100, deadline=None)
@given(source=lines, target=lines, third=lines)
def test_scale_is_reciprocal_and_transitive(source, target, third):
    forward = force_scale(source, target)
    assert forward > 0
    assert forward * force_scale(target, source) == pytest.approx(1.0)
    assert force_scale(source, third) == pytest.approx(forward * force_scale(target, third))


@settings(max_examples=50, deadline=None)
@given(source=lines, target=lines, stiffer=st.floats(1.01, 10.0))
def test_scale_grows_with_stiffness_and_shrinks_with_clearance(source, target, stiffer):
    base = force_scale(source, target)
    assert force_scale(source, dict(target, bending_stiffness_Nm2=target["bending_stiffness_Nm2"] * stiffer)) > base
    looser = dict(target, clearance_mm=target["clearance_mm"] + 1.0)
    assert force_scale(source, looser) <= base


@pytest.mark.parametrize(
    "line, field",
    [
        ({k: v for k, v in TYPE_B.items() if k != "bending_stiffness_Nm2"}, "target.bending_stiffness_Nm2"),
        (dict(TYPE_B, clearance_mm=-1.0), "target.clearance_mm"),
        (dict(TYPE_B, bending_stiffness_Nm2="stiff"), "target.bending_stiffness_Nm2"),
        ("B", "target"),
    ],
)
def test_scale_names_the_bad_line_field(line, field):
    with pytest.raises(InvalidInputError) as err:
        force_scale(TYPE_A, line)
    assert err.value.field == field


@settings(max_examples=20, deadline=None)
@given(k=st.floats(1e-3, 1e3), classes=st.sets(st.integers(1, 18), min_size=1, max_size=3))
def test_calibration_recovers_a_pure_magnitude_change_from_a_few_cases(measured, k, classes):
    X, y = measured
    subset = np.isin(y, sorted(classes))
    recording, labels = k * X[subset], y[subset]
    assert calibrate_scale(X, recording, source_y=y, calibration_y=labels) == pytest.approx(k, rel=1e-9)
    # Without its labels the recording is labelled by the source's fuzzy rules, which ignore magnitudes.
    assert calibrate_scale(X, recording, source_y=y) == pytest.approx(k, rel=0.05)


def test_unlabelled_calibration_compares_magnitude_quantiles(measured):
    X, _ = measured
    assert calibrate_scale(X, 0.3 * X) == pytest.approx(0.3)


def test_calibration_on_a_fresh_recording_of_a_weaker_line(measured):
    X, y = measured
    recording, labels = synthetic_probe(15, rng=32, magnitude_N=5.0 * 0.25)
    for estimate in (
        calibrate_scale(X, recording, source_y=y, calibration_y=labels),
        calibrate_scale(X, recording, source_y=y),
        calibrate_scale(X, recording),
    ):
        assert estimate == pytest.approx(0.25, rel=0.25)


def test_calibration_rejects_an_unloaded_recording(measured):
    X, y = measured
    with pytest.raises(InvalidInputError) as err:
        calibrate_scale(X, np.zeros((50, 5)), source_y=y)
    assert err.value.field == "calibration_X"
    with pytest.raises(InvalidInputError) as err:
        calibrate_scale(X, X[:10], calibration_y=y[:10])
    assert err.value.field == "calibration_y"

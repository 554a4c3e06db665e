"""The probe protocol: case table (agrees with learning's codec), counts, scripted operator, label audit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learning.classes import MOTIONS, class_of, motion_of
from learning.features import window_bounds, window_features
from sim.errors import InvalidParameterError
from sim.protocol import (
    CASE_SIGNS,
    N_CASES,
    ProbeProtocol,
    ScriptedOperator,
    case_number,
    case_signs,
    instruction,
    sample_bounds,
    window_means,
)


def test_case_table_is_the_learning_class_codec():
    assert N_CASES == 18
    np.testing.assert_array_equal(CASE_SIGNS, MOTIONS)
    for k in range(1, 19):
        assert case_signs(k) == tuple(motion_of(k))
        assert case_number(*case_signs(k)) == class_of(*case_signs(k)) == k
        assert instruction(k) == motion_of(k).describe()


def test_paper_counts():
    p = ProbeProtocol()
    assert p.samples_per_case == 300
    assert p.total_samples == 5400
    assert len(sample_bounds(20000)) == 300


@given(n=st.integers(0, 50000), sample=st.sampled_from([15.0, 10.0, 7.0, 30.0, 15.5]))
@settings(max_examples=60, deadline=None)
def test_sample_bounds_match_learning_windows(n, sample):
    np.testing.assert_array_equal(sample_bounds(n, sample_rate_hz=sample), window_bounds(n, sample_rate_hz=sample))


@pytest.mark.parametrize("n", [0, 65, 66, 67, 133, 134, 200, 19999, 20000])
def test_sample_bounds_at_window_edges(n):
    np.testing.assert_array_equal(sample_bounds(n), window_bounds(n))


def test_window_means_match_learning_features():
    rng = np.random.default_rng(1)
    wrench = rng.normal(size=(3001, 6))
    bounds = sample_bounds(len(wrench))
    np.testing.assert_allclose(window_means(wrench[:, [0, 1, 2, 3, 5]], bounds), window_features(wrench))


def test_cases_give_instructions_and_roll_signs():
    p = ProbeProtocol(sleeve_roll_deg=2.5, push_amplitude_mm=2.0)
    cases = p.cases()
    assert [c.number for c in cases] == list(range(1, 19))
    c = p.case(14)  # + x, − z, roll −
    assert (c.dx, c.dz, c.dphi) == (1, -1, -1)
    assert c.sleeve_roll_deg == -2.5 and c.push_mm == (2.0, -2.0)
    assert c.text == "push +x, push −z, sleeve roll −"
    assert p.take_condition(14).sleeve_roll_deg == -2.5


def test_bad_parameters_name_the_field():
    with pytest.raises(InvalidParameterError) as err:
        ProbeProtocol(duration_s=-1)
    assert err.value.field == "duration_s"
    with pytest.raises(InvalidParameterError) as err:
        ProbeProtocol.from_dict({"speed": 1})
    assert err.value.field == "speed"
    with pytest.raises(InvalidParameterError):
        case_signs(19)


@pytest.mark.parametrize("case", [1, 9, 10, 14, 18])
def test_scripted_operator_pushes_the_case_direction_smoothly(case):
    p = ProbeProtocol()
    op = ScriptedOperator(p, rng=3)
    op.begin_take(case)
    t = np.arange(0, 4.0, 0.001)
    off = np.array([op.offset_mm(ti) for ti in t])
    dx, dz, _ = case_signs(case)
    np.testing.assert_allclose(off[0], 0.0, atol=1e-12)  # starts from rest
    after = off[t > p.ramp_s]
    for axis, sign in enumerate((dx, dz)):
        if sign:
            assert np.all(sign * after[:, axis] > 0.5 * p.push_amplitude_mm * (1 - p.amplitude_spread))
        else:
            assert np.all(np.abs(after[:, axis]) <= p.hold_jitter_mm + 1e-12)
    # hand-like: no step, bounded velocity (amplitude / ramp time scale)
    velocity = np.abs(np.diff(off, axis=0)) / 0.001
    assert velocity.max() < 3 * p.push_amplitude_mm * (1 + p.amplitude_spread) / p.ramp_s


def test_operator_amplitude_varies_between_takes_and_is_seeded():
    p = ProbeProtocol()

    def amplitudes(seed):
        op = ScriptedOperator(p, rng=seed)
        out = []
        for _ in range(5):
            op.begin_take(17)
            out.append(op.offset_mm(3.0))
        return np.array(out)

    a = amplitudes(7)
    np.testing.assert_array_equal(a, amplitudes(7))
    assert np.ptp(a[:, 0]) > 0.05 * p.push_amplitude_mm
    assert not np.array_equal(a, amplitudes(8))


def test_audit_flags_contradicting_motion():
    p = ProbeProtocol(push_amplitude_mm=3.0, audit_fraction=0.35, sleeve_roll_deg=3.0)
    motion = np.array(
        [
            [3.0, 0.0],  # fine for case 15 (+x, hold z, roll +)
            [0.2, 0.0],  # not pushed in x
            [-3.0, 0.0],  # pushed the wrong way
            [3.0, 2.0],  # z pushed although held
            [3.0, 0.0],
        ]
    )  # roll wrong sign
    roll = np.array([3.0, 3.0, 3.0, 3.0, -3.0])
    audit = p.audit(15, motion, roll)
    np.testing.assert_array_equal(audit.flagged, [False, True, True, True, True])
    assert audit.n_flagged == 4
    assert audit.reasons[0] == ""
    assert "x:" in audit.reasons[1] and "z:" in audit.reasons[3] and "roll" in audit.reasons[4]


def test_audit_of_the_scripted_operator_flags_only_the_ramp():
    p = ProbeProtocol()
    op = ScriptedOperator(p, rng=0)
    for case in range(1, 19):
        op.begin_take(case)
        t = np.arange(0, 5.0, 0.001)
        off = np.array([op.offset_mm(ti) for ti in t])
        bounds = sample_bounds(len(t))
        audit = p.audit(case, window_means(off, bounds), np.full(len(bounds), p.case(case).sleeve_roll_deg))
        late = bounds[:, 0] * 0.001 > p.ramp_s
        assert not audit.flagged[late].any()
        if case_signs(case)[:2] != (0, 0):
            assert audit.flagged[0]

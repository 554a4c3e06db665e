"""Label audit and take windows: flags what contradicts the class, windows are the kernel's."""

from __future__ import annotations

import numpy as np
import pytest

from sim.contact_state import CLASSES, window_bounds, window_features
from sim.errors import InvalidParameterError
from sim.label_audit import audit_labels, window_take
from sim.protocol import ProbeProtocol
from sim.scripted_operator import ScriptedOperator


def test_audit_flags_contradicting_motion():
    p = ProbeProtocol(push_amplitude_mm=3.0, audit_fraction=0.35, sleeve_roll_deg=3.0)
    motion = np.array(
        [
            [3.0, 0.0],  # fine for class 15 (+x, hold z, roll +)
            [0.2, 0.0],  # not pushed in x
            [-3.0, 0.0],  # pushed the wrong way
            [3.0, 2.0],  # z pushed although held
            [3.0, 0.0],  # roll wrong sign (below)
        ]
    )
    roll = np.array([3.0, 3.0, 3.0, 3.0, -3.0])
    audit = audit_labels(p, 15, motion, roll)
    np.testing.assert_array_equal(audit.flagged, [False, True, True, True, True])
    assert audit.n_flagged == 4 and audit.label == 15
    assert audit.reasons[0] == ""
    assert "x:" in audit.reasons[1] and "z:" in audit.reasons[3] and "roll" in audit.reasons[4]


def test_audit_of_the_scripted_operator_flags_only_the_ramp():
    p = ProbeProtocol()
    op = ScriptedOperator(p, rng=0)
    t = np.arange(0, 5.0, 0.001)
    for label in CLASSES:
        case = p.case(label)
        op.begin_take(case)
        offset_m = np.array([[x / 1000, 0.0, z / 1000] for x, z in (op.offset_mm(ti) for ti in t)])
        roll_rad = np.full(len(t), np.radians(case.sleeve_roll_deg))
        windows = window_take(p, np.zeros((len(t), 6)), offset_m, roll_rad)
        audit = audit_labels(p, label, windows.motion_mm, windows.roll_deg)
        late = windows.bounds[:, 0] * 0.001 > p.ramp_s
        assert not audit.flagged[late].any()
        if (case.dx, case.dz) != (0, 0):
            assert audit.flagged[0]


def test_window_take_is_the_kernel_windowing():
    rng = np.random.default_rng(4)
    n = 2345
    wrench = rng.normal(size=(n, 6))
    offset = rng.normal(size=(n, 3)) * 1e-3
    roll = rng.normal(size=n) * 0.05
    p = ProbeProtocol()
    windows = window_take(p, wrench, offset, roll, max_windows=20)
    np.testing.assert_array_equal(windows.bounds, window_bounds(n)[:20])
    np.testing.assert_array_equal(windows.X, window_features(wrench)[:20])
    a, b = windows.bounds[3]
    np.testing.assert_allclose(windows.motion_mm[3], offset[a:b, [0, 2]].mean(axis=0) * 1000.0)
    np.testing.assert_allclose(windows.roll_deg[3], np.degrees(roll[a:b].mean()))


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda p: audit_labels(p, 0, np.zeros((2, 2)), np.zeros(2)), "label"),
        (lambda p: audit_labels(p, 3, np.zeros((2, 2)), np.zeros(3)), "roll_deg"),
        (lambda p: window_take(p, np.zeros((10, 5)), np.zeros((10, 3)), np.zeros(10)), "wrench"),
        (lambda p: window_take(p, np.full((10, 6), np.nan), np.zeros((10, 3)), np.zeros(10)), "wrench"),
        (lambda p: window_take(p, np.zeros((10, 6)), np.zeros((9, 3)), np.zeros(10)), "line_offset_m"),
    ],
)
def test_bad_input_names_the_field(call, field):
    with pytest.raises(InvalidParameterError) as info:
        call(ProbeProtocol())
    assert info.value.field == field and info.value.allowed

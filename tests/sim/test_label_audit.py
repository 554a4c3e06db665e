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


def _scripted_take_audit(p: ProbeProtocol, label: int, duration_s: float = 5.0):
    op = ScriptedOperator(p, rng=label)
    case = p.case(label)
    op.begin_take(case)
    t = np.arange(0, duration_s, 0.001)
    offset_m = np.array([[x / 1000, 0.0, z / 1000] for x, z in (op.offset_mm(ti) for ti in t)])
    roll_rad = np.full(len(t), np.radians(case.sleeve_roll_deg))
    windows = window_take(p, np.zeros((len(t), 6)), offset_m, roll_rad)
    return windows, audit_labels(p, label, windows.motion_mm, windows.roll_deg)


@pytest.mark.parametrize("label", CLASSES)
def test_a_scripted_take_passes_the_audit(label):
    windows, audit = _scripted_take_audit(ProbeProtocol(), label)
    assert len(windows.bounds) and audit.n_flagged == 0, audit.reasons


@pytest.mark.parametrize("label", [c for c in CLASSES if ProbeProtocol().case(c).dx or ProbeProtocol().case(c).dz])
def test_without_settling_the_ramp_in_is_flagged_and_nothing_after_it(label):
    p = ProbeProtocol(settle_s=0.0)
    windows, audit = _scripted_take_audit(p, label)
    late = windows.bounds[:, 0] * 0.001 > p.ramp_s
    assert audit.flagged[0] and not audit.flagged[late].any()


def test_windows_start_after_the_settling():
    p = ProbeProtocol(settle_s=0.5)
    n = 2000
    rng = np.random.default_rng(1)
    wrench = rng.normal(size=(n, 6))
    windows = window_take(p, wrench, np.zeros((n, 3)), np.zeros(n))
    np.testing.assert_array_equal(windows.bounds, window_bounds(n - 500) + 500)
    np.testing.assert_allclose(windows.X, window_features(wrench[500:]))
    assert len(window_take(p, wrench[:400], np.zeros((400, 3)), np.zeros(400)).bounds) == 0


def test_window_take_is_the_kernel_windowing():
    rng = np.random.default_rng(4)
    n = 2345
    wrench = rng.normal(size=(n, 6))
    offset = rng.normal(size=(n, 3)) * 1e-3
    roll = rng.normal(size=n) * 0.05
    p = ProbeProtocol(settle_s=0.0)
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

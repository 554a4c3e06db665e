"""The scripted operator: pushes the case direction smoothly, varies per take, is seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.protocol import ProbeProtocol
from sim.scripted_operator import ScriptedOperator


@pytest.mark.parametrize("label", [1, 9, 10, 14, 18])
def test_scripted_operator_pushes_the_case_direction_smoothly(label):
    p = ProbeProtocol()
    op = ScriptedOperator(p, rng=3)
    case = p.case(label)
    op.begin_take(case)
    t = np.arange(0, 4.0, 0.001)
    off = np.array([op.offset_mm(ti) for ti in t])
    np.testing.assert_allclose(off[0], 0.0, atol=1e-12)  # starts from rest
    after = off[t > p.ramp_s]
    for axis, sign in enumerate((case.dx, case.dz)):
        if sign:
            assert np.all(sign * after[:, axis] > 0.5 * p.push_amplitude_mm * (1 - p.amplitude_spread))
        else:
            assert np.all(np.abs(after[:, axis]) <= p.hold_jitter_mm + 1e-12)
    # hand-like: no step, bounded velocity (amplitude / ramp time scale)
    velocity = np.abs(np.diff(off, axis=0)) / 0.001
    assert velocity.max() < 3 * p.push_amplitude_mm * (1 + p.amplitude_spread) / p.ramp_s


def test_command_is_the_offset_in_metres_with_the_case_roll():
    p = ProbeProtocol()
    op = ScriptedOperator(p, rng=1)
    op.begin_take(p.case(14))
    command = op.command(2.0, None)
    x_mm, z_mm = op.offset_mm(2.0)
    assert command.line_offset_m == (x_mm / 1000.0, 0.0, z_mm / 1000.0)
    assert command.sleeve_roll_rad == math.radians(-p.sleeve_roll_deg) and command.advance


def test_operator_amplitude_varies_between_takes_and_is_seeded():
    p = ProbeProtocol()

    def amplitudes(seed):
        op = ScriptedOperator(p, rng=seed)
        out = []
        for _ in range(5):
            op.begin_take(p.case(17))
            out.append(op.offset_mm(3.0))
        return np.array(out)

    a = amplitudes(7)
    np.testing.assert_array_equal(a, amplitudes(7))
    assert np.ptp(a[:, 0]) > 0.05 * p.push_amplitude_mm
    assert not np.array_equal(a, amplitudes(8))


def _array_offset_mm(op: ScriptedOperator, take_time_s: float) -> np.ndarray:
    """The offset as the array formula of the class docstring (ramp × (amplitude + jitter)), the oracle."""
    tau = min(max(take_time_s / op.protocol.ramp_s, 0.0), 1.0)
    ramp = tau**3 * (10 - 15 * tau + 6 * tau**2)
    jitter = op._jit_mm * np.sin(2 * np.pi * op._freq_hz * take_time_s + op._phase).sum(axis=1)
    return op._amp_mm * ramp + jitter * ramp


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 18),
    st.integers(0, 2**32 - 1),
    st.lists(st.floats(0.0, 8.0, allow_nan=False), min_size=1, max_size=20),
)
def test_the_per_step_offset_is_the_array_formula_to_the_last_bit(label, seed, times):
    op = ScriptedOperator(rng=seed)
    op.begin_take(op.protocol.case(label))
    for t in times:
        np.testing.assert_array_equal(op.offset_mm(t), _array_offset_mm(op, t))

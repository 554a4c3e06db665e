"""The compiled per-step readout against the plain-float formulas it computes, and the NaN/Inf test."""

import math

import mujoco
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import readout
from sim.readout import all_finite, read_step, sound_state

coord = st.floats(-0.2, 0.2, allow_nan=False)
unit = st.floats(-1.0, 1.0, allow_nan=False)


def _rotation(values):
    quat = np.array(values, dtype=float)
    quat = quat / np.linalg.norm(quat) if np.linalg.norm(quat) > 1e-3 else np.array([1.0, 0.0, 0.0, 0.0])
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat


@settings(max_examples=200, deadline=None)
@given(
    st.lists(coord, min_size=12, max_size=12),
    st.lists(unit, min_size=4, max_size=4),
    st.lists(unit, min_size=4, max_size=4),
    st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=9, max_size=9),
    st.lists(st.floats(-100.0, 100.0, allow_nan=False), min_size=6, max_size=6),
)
def test_read_step_matches_the_geometry_in_numpy(points, sleeve_q, sensor_q, speeds, wrench):
    tip_pair, sleeve_pos, sensor_pos = np.array(points[:6]), np.array(points[6:9]), np.array(points[9:])
    sleeve_mat, sensor_mat = _rotation(sleeve_q), _rotation(sensor_q).reshape(3, 3)
    speed, force = np.array(speeds), np.array(wrench)
    radius = 0.009
    out = np.zeros(readout.N_READOUT)
    read_step(tip_pair, sleeve_pos, sleeve_mat, sensor_pos, sensor_mat[:, 1], speed, force, radius, out)
    frame = sleeve_mat.reshape(3, 3)  # world from sleeve frame (columns: the sleeve's axes)
    tip, neighbour = tip_pair[:3], tip_pair[3:]
    edge = tip - neighbour
    end = tip + edge * radius / max(np.linalg.norm(edge), 1e-12)
    np.testing.assert_allclose(out[:3], frame.T @ (end - sleeve_pos), rtol=1e-12, atol=1e-12)
    assert math.isclose(out[readout.ROLL], math.atan2(frame[2, 1], frame[1, 1]), rel_tol=1e-12, abs_tol=1e-12)
    along = sensor_mat[:, 1] @ frame[:, 1]
    if along > 0.1:
        expected = (sensor_pos - sleeve_pos) @ frame[:, 1] / along
        assert math.isclose(out[readout.ENTRANCE_DISTANCE], expected, rel_tol=1e-9, abs_tol=1e-12)
    else:
        assert math.isnan(out[readout.ENTRANCE_DISTANCE])
    cap = frame.T @ (tip - sleeve_pos)
    np.testing.assert_allclose(out[[readout.CAP_U, readout.CAP_W]], cap[[0, 2]], rtol=1e-12, atol=1e-12)
    assert math.isclose(out[readout.SPEED_SQ], speed @ speed, rel_tol=1e-12, abs_tol=1e-15)
    assert out[readout.SPEED_MAX] == np.abs(speed).max()
    assert math.isclose(out[readout.FORCE], np.linalg.norm(force[:3]), rel_tol=1e-12, abs_tol=1e-15)


def test_read_step_reports_a_nan_line_speed_as_nan():
    speed = np.array([0.1, np.nan, 5.0])
    out = np.zeros(readout.N_READOUT)
    read_step(np.ones(6), np.zeros(3), np.eye(3).ravel(), np.zeros(3), np.eye(3)[:, 1], speed, np.zeros(6), 0.01, out)
    assert math.isnan(out[readout.SPEED_MAX]) and math.isnan(out[readout.SPEED_SQ])


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
)
def test_all_finite_is_numpys_isfinite_of_both(a, b):
    x, y = np.array(a, dtype=float), np.array(b, dtype=float)
    assert all_finite(x, y) == bool(np.isfinite(x).all() and np.isfinite(y).all())


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6),
    st.lists(st.integers(0, 5), min_size=7, max_size=7),
    st.integers(0, 12),
)
def test_sound_state_is_finite_and_the_watched_warnings_unchanged(values, counts, baseline):
    state = np.array(values, dtype=float)
    warnings = np.array(counts, dtype=np.int32)  # MuJoCo's counters are C ints
    watched = np.array([1, 3, 4], dtype=np.intp)
    expected = bool(np.isfinite(state).all()) and int(warnings[watched].sum()) == baseline
    assert sound_state(state, np.zeros(2), warnings, watched, baseline) == expected


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(-50.0, 50.0, allow_nan=False), min_size=6, max_size=6),
    st.lists(coord, min_size=12, max_size=12),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3),
    st.integers(0, 3),
)
def test_sense_and_read_is_the_sensor_sample_then_the_readout_then_the_state_test(efc, points, state, baseline):
    """The one fused call equals its three parts in order, with the readout's force from the sensor's output."""
    from sim.ft_sensor import FTSensor, FTSensorConfig, clamp_sample

    rows, frame = np.arange(6), np.eye(3)[[1, 0, 2]]
    p = np.array(points)
    warnings, watched = np.array([0, 1, 2, 0], dtype=np.int32), np.array([1, 2], dtype=np.intp)
    speed, qpos = p[6:12] * 5.0, np.zeros(2)
    results = []
    for fused in (True, False):
        sensor = FTSensor(FTSensorConfig(), 0.001, np.random.default_rng(4))
        sensor.reset(np.random.default_rng(4), np.ones(6))
        true, out = np.zeros(6), np.zeros(readout.N_READOUT)
        noise, *chain = sensor.sample_state
        geometry = (p[:6], p[6:9], np.eye(3).ravel(), p[9:12], np.eye(3)[:, 1], speed)
        if fused:
            sound = readout.sense_and_read(
                np.array(efc), rows, sensor.take_sample(), baseline, p[:3], p[3:6], frame, true, noise, *chain,
                np.array(state), qpos, warnings, watched, *geometry, sensor.output, 0.01, out,
            )  # fmt: skip
        else:
            clamp_sample(np.array(efc), rows, p[:3], p[3:6], frame, true, noise, sensor.take_sample(), *chain)
            read_step(*geometry, sensor.output, 0.01, out)
            sound = sound_state(np.array(state), qpos, warnings, watched, baseline)
        results.append((sound, true, sensor.output.copy(), out))
    (sound_a, *arrays_a), (sound_b, *arrays_b) = results
    assert sound_a == sound_b
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(arrays_a, arrays_b, strict=True))
    force = results[0][3][readout.FORCE]  # the readout saw this step's sensor output, not the last one
    assert math.isclose(force, float(np.linalg.norm(results[0][2][:3])), rel_tol=1e-12, abs_tol=1e-15)

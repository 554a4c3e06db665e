"""Wrist F/T sensor model: tare, noise, 12-bit A/D over the stated range, low-pass, determinism."""

import math

import mujoco
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.ft_sensor import FTSensor, FTSensorConfig, clamp_sample, clamp_wrench


def _run(config, wrench, steps, seed=0, tare_steps=200):
    sensor = FTSensor(config, 0.001, np.random.default_rng(seed))
    sensor.reset(np.random.default_rng(seed), wrench)
    for _ in range(tare_steps):
        sensor.update(wrench)
        sensor.accumulate_tare()
    sensor.apply_tare()
    return sensor, np.array([sensor.update(wrench).copy() for _ in range(steps)])


def test_tare_removes_a_constant_load():
    load = np.array([3.0, -14.7, 2.0, 0.5, -0.2, 1.0])
    _, out = _run(FTSensorConfig(), load, 500)
    assert np.all(np.abs(out.mean(axis=0)) < [0.02, 0.02, 0.02, 0.002, 0.002, 0.002])


def test_step_after_tare_is_seen_with_its_sign_and_size():
    config = FTSensorConfig()
    sensor, _ = _run(config, np.zeros(6), 10)
    step = np.array([-5.0, 1.0, 2.0, 0.3, 0.0, -0.9])
    readings = np.array([sensor.update(step).copy() for _ in range(300)])
    assert np.allclose(readings[-100:].mean(axis=0), step, atol=0.03)


def test_low_pass_time_constant():
    config = FTSensorConfig(force_noise_N=0.0, moment_noise_Nm=0.0, cutoff_hz=30.0)
    sensor, _ = _run(config, np.zeros(6), 1)
    step = np.array([100.0, 0, 0, 0, 0, 0])
    readings = np.array([sensor.update(step)[0] for _ in range(60)])
    tau_steps = 1000.0 / (2 * math.pi * 30.0)  # ~5.3 ms at 1 kHz
    k = int(np.searchsorted(readings, 100.0 * (1 - math.exp(-1))))
    assert abs(k + 1 - tau_steps) <= 1.0


def test_readings_are_12_bit_codes_and_clip_at_full_scale():
    config = FTSensorConfig(force_noise_N=0.0, moment_noise_Nm=0.0)
    lsb = config.lsb()
    assert math.isclose(lsb[0], 300.0 / 4096) and math.isclose(lsb[3], 30.0 / 4096)
    sensor, _ = _run(config, np.zeros(6), 1, tare_steps=0)
    big = np.array([400.0, -400.0, 1.234, 40.0, -40.0, 0.0123])
    for _ in range(400):
        out = sensor.update(big)
    assert np.allclose(out[[0, 1, 3, 4]], [150.0, -150.0, 15.0, -15.0], atol=lsb[0])
    codes = out / lsb
    assert np.allclose(codes, np.rint(codes))


def test_noise_level_and_seed_determinism():
    config = FTSensorConfig(force_noise_N=0.5, moment_noise_Nm=0.05, cutoff_hz=400.0)
    _, a = _run(config, np.zeros(6), 3000, seed=7)
    _, b = _run(config, np.zeros(6), 3000, seed=7)
    _, c = _run(config, np.zeros(6), 3000, seed=8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    sd = a.std(axis=0)
    assert 0.2 < sd[0] < 0.5 and 0.02 < sd[3] < 0.05  # the low-pass removes part of the white noise


# ---------------------------------------------------------------- compiled kernels vs plain references

finite = st.floats(-100.0, 100.0, allow_nan=False)


def _rotation(values):
    quat = np.array(values, dtype=float)
    quat = quat / np.linalg.norm(quat) if np.linalg.norm(quat) > 1e-3 else np.array([1.0, 0.0, 0.0, 0.0])
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(finite, min_size=8, max_size=8),
    st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
)
def test_clamp_wrench_is_the_reaction_about_clamp_point_0_in_the_sensor_frame(forces, points, quat):
    efc_force = np.array(forces)
    rows = np.array([7, 1, 2, 3, 4, 0])  # any order: connect 0 is rows[:3], connect 1 rows[3:]
    point0, point1 = np.array(points[:3]), np.array(points[3:])
    frame = _rotation(quat)
    got = clamp_wrench(efc_force, rows, point0, point1, frame, np.zeros(6))
    f0, f1 = efc_force[rows[:3]], efc_force[rows[3:]]
    world = np.concatenate([-(f0 + f1), -np.cross(point1 - point0, f1)])
    np.testing.assert_allclose(got, np.concatenate([frame.T @ world[:3], frame.T @ world[3:]]), rtol=1e-12, atol=1e-9)


def test_clamp_rows_beyond_the_constraint_array_give_nan():
    out = clamp_wrench(np.zeros(4), np.arange(6), np.zeros(3), np.ones(3), np.eye(3), np.zeros(6))
    assert np.all(np.isnan(out))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-200.0, 200.0), min_size=6, max_size=6), st.integers(0, 2**32 - 1))
def test_sensor_chain_matches_the_plain_numpy_chain_bit_for_bit(load, seed):
    config = FTSensorConfig()
    wrench = np.array(load)
    sensor, out = _run(config, wrench, 50, seed=seed, tare_steps=20)
    # The same chain in numpy: noise, low-pass, 12-bit A/D with clipping, tare of the mean raw reading.
    noise = np.random.default_rng(seed).standard_normal((4096, 6)) * np.array([0.05] * 3 + [0.004] * 3)
    alpha = 1.0 - math.exp(-2.0 * math.pi * config.cutoff_hz * 0.001)
    lsb, top = config.lsb(), config.full_scale()
    filtered, raw = wrench.copy(), []
    for k in range(70):
        filtered = filtered + (wrench + noise[k] - filtered) * alpha
        raw.append(np.maximum(np.minimum(np.rint(filtered / lsb) * lsb, top), -top))
    tare = np.sum(raw[:20], axis=0) / 20
    assert np.array_equal(out, np.array(raw[20:]) - tare)


def test_clamp_sample_on_the_sensor_state_is_clamp_wrench_then_update():
    rng = np.random.default_rng(5)
    a = FTSensor(FTSensorConfig(), 0.001, np.random.default_rng(1))
    b = FTSensor(FTSensorConfig(), 0.001, np.random.default_rng(1))
    a.reset(np.random.default_rng(2), np.zeros(6))
    b.reset(np.random.default_rng(2), np.zeros(6))
    rows, frame = np.arange(6), np.eye(3)[[1, 0, 2]]
    true_a, true_b = np.zeros(6), np.zeros(6)
    noise, *state = a.sample_state
    for _ in range(5000):  # more than one noise block: take_sample must refill as update does
        efc, p0, p1 = rng.normal(size=6) * 20.0, rng.normal(size=3), rng.normal(size=3)
        clamp_sample(efc, rows, p0, p1, frame, true_a, noise, a.take_sample(), *state)
        out_b = b.update(clamp_wrench(efc, rows, p0, p1, frame, true_b))
        assert np.array_equal(true_a, true_b) and np.array_equal(a.output, out_b)

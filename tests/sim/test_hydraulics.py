"""Servo-valve actuation: torque limits from pressure × geometry, the 120 Hz lag, the 12-bit D/A."""

import math

import mujoco
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.hydraulics import (
    ARM_ACTUATORS,
    SUPPLY_PRESSURE_PA,
    JointActuator,
    actuator_mjcf,
    quantize_command,
    torque_limits_Nm,
    valve_time_constant_s,
)


def test_torque_limit_is_pressure_times_geometry():
    cylinder = JointActuator("cylinder", area_m2=1.0e-3, moment_arm_m=0.05)
    vane = JointActuator("vane", displacement_m3_rad=2.0e-5)
    assert math.isclose(cylinder.torque_limit_Nm(), 10e6 * 1e-3 * 0.05)
    assert math.isclose(vane.torque_limit_Nm(), 200.0)
    limits = torque_limits_Nm()
    assert limits.shape == (6,)
    # Proximal joints carry the arm: they must be much stronger than the wrist.
    assert limits[:3].min() > 4 * limits[3:].max()
    assert math.isclose(limits[1], SUPPLY_PRESSURE_PA * math.pi * 0.05**2 / 4 * 0.08)
    assert len(ARM_ACTUATORS) == 6


def _single_joint_model(timestep_s: float) -> mujoco.MjModel:
    act = actuator_mjcf("", "hinge", 100.0, valve_time_constant_s())
    xml = f"""<mujoco><option timestep="{timestep_s}" gravity="0 0 0"/><worldbody>
      <body><joint name="hinge" type="hinge" axis="0 0 1"/><geom type="box" size=".1 .1 .1" mass="1"/></body>
      </worldbody><actuator>{act}</actuator></mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def test_servo_lag_time_constant_matches_120_hz_bandwidth():
    tau = valve_time_constant_s()
    assert math.isclose(tau, 1.0 / (2 * math.pi * 120.0))
    dt = 1e-5
    model = _single_joint_model(dt)
    data = mujoco.MjData(model)
    data.ctrl[0] = 1.0
    times, forces = [], []
    for _ in range(int(6 * tau / dt)):
        mujoco.mj_step(model, data)
        times.append(data.time)
        forces.append(data.actuator_force[0])
    forces = np.array(forces) / 100.0
    t63 = times[int(np.searchsorted(forces, 1.0 - math.exp(-1.0)))]
    assert abs(t63 - tau) < 0.03 * tau
    assert abs(forces[-1] - (1.0 - math.exp(-6.0))) < 0.01


def test_servo_lag_is_exact_at_the_control_rate():
    model = _single_joint_model(0.001)
    data = mujoco.MjData(model)
    data.ctrl[0] = 1.0
    mujoco.mj_step(model, data)
    mujoco.mj_step(model, data)  # force uses the activation at the start of a step
    assert math.isclose(data.act[0], 1.0 - math.exp(-2 * 0.001 / valve_time_constant_s()), rel_tol=1e-6)


def test_torque_saturates_at_the_limit():
    model = _single_joint_model(0.001)
    assert np.allclose(model.actuator_forcerange[0], [-100.0, 100.0])
    assert np.allclose(model.actuator_ctrlrange[0], [-1.0, 1.0])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=1, max_size=12))
def test_da_quantisation_has_4096_levels_and_half_lsb_error(values):
    u = np.array(values)
    out = quantize_command(u.copy(), np.empty_like(u))
    lsb = 2.0 / 4095
    clipped = np.clip(u, -1, 1)
    assert np.all(np.abs(out - clipped) <= lsb / 2 + 1e-12)
    codes = (out + 1.0) / lsb
    assert np.allclose(codes, np.rint(codes), atol=1e-6)
    assert codes.min() >= -1e-9 and codes.max() <= 4095 + 1e-9

"""Cartesian impedance of one hydraulic arm: stiffness against a wall, encoder quantisation, tracking."""

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.arm import ArmGeometry, actuators_mjcf, arm_mjcf, solve_ik
from sim.errors import SimError
from sim.hydraulics import quantize_command, torque_limits_Nm
from sim.impedance import (
    ArmBinding,
    ImpedanceController,
    ImpedanceGains,
    orientation_error,
    quantize_angles,
    site_jacobian,
)

RESOLUTION = math.radians(0.044)
WALL_Y = -0.005  # wall face (normal +y) 5 mm in front of the gripper's start


def _arm_with_wall():
    probe = '<geom name="probe" type="sphere" size="0.01" contype="1" conaffinity="1" mass="0"/>'
    arm = arm_mjcf("left/", (0.0, 0.69, -0.55), -math.pi / 2, probe)
    xml = f"""<mujoco><compiler angle="radian"/>
      <option timestep="0.001" integrator="discrete" solver="Newton" cone="elliptic"/>
      <worldbody>{arm}
        <geom name="wall" type="box" size="0.2 0.05 0.2" pos="0 {WALL_Y - 0.01 - 0.05} 0" contype="1" conaffinity="1"
              solref="0.002 1" solimp="0.999 0.9999 0.0005"/>
      </worldbody><actuator>{actuators_mjcf("left/")}</actuator></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    solve_ik(
        model,
        data,
        "left/ft",
        "left/",
        np.zeros(3),
        np.array([1.0, 0, 0, 0]),
        np.array([0.0, -0.6, 1.2, 0.0, -0.6, 0.0]),
    )
    mujoco.mj_forward(model, data)
    return model, data


def _controller(model, stiffness):
    arm = ArmBinding(model.site("left/ft").id, 0, 0, 0)
    gains = ImpedanceGains(stiffness=stiffness, damping_ratio=0.7)
    return ImpedanceController(model, (arm,), (gains,), torque_limits_Nm(), RESOLUTION)


def _wall_force(model, data):
    """Force of the wall on the probe, world frame, N."""
    probe = model.geom("probe").id
    total = np.zeros(3)
    f = np.zeros(6)
    for i in range(data.ncon):
        mujoco.mj_contactForce(model, data, i, f)
        # mj_contactForce gives the force on the second geom of the pair.
        sign = 1.0 if data.contact[i].geom[1] == probe else -1.0
        total += sign * (data.contact[i].frame.reshape(3, 3).T @ f[:3])
    return total


@pytest.mark.parametrize("k_y", [2000.0, 5000.0])
def test_steady_force_against_wall_is_stiffness_times_penetration(k_y):
    model, data = _arm_with_wall()
    ctl = _controller(model, (20000.0, k_y, 20000.0, 1000.0, 1000.0, 1000.0))
    ctl.reset(data)
    penetration = 0.008
    # The probe surface meets the wall after 5 mm; command 8 mm beyond that.
    ctl.target_pos[0] = (0.0, WALL_Y - penetration, 0.0)
    for _ in range(2500):
        ctl.step(data)
        mujoco.mj_step(model, data)
    force = _wall_force(model, data)
    assert data.ncon > 0
    assert force[1] == pytest.approx(k_y * penetration, rel=0.10)


def test_free_space_tracking_settles_on_the_target():
    model, data = _arm_with_wall()
    ctl = _controller(model, (20000.0, 5000.0, 20000.0, 1000.0, 1000.0, 1000.0))
    ctl.reset(data)
    ctl.target_pos[0] = (0.003, 0.010, -0.002)
    for _ in range(1500):
        ctl.step(data)
        mujoco.mj_step(model, data)
    assert data.ncon == 0
    error = data.site_xpos[model.site("left/ft").id] - ctl.target_pos[0]
    # Within about one encoder count at the ~0.7 m lever of the shoulder and elbow, plus the deadband the
    # joint seal friction (ArmGeometry.friction_loss_Nm, ~4 N·m at that lever) leaves against stiffness K.
    stiffness = np.array([20000.0, 5000.0, 20000.0])
    deadband = ArmGeometry().friction_loss_Nm[1] / 0.7 / stiffness
    assert np.all(np.abs(error) < 0.7 * RESOLUTION * 1.5 + deadband)
    assert np.linalg.norm(error) < 0.3 * np.linalg.norm(ctl.target_pos[0])  # it did move towards the target
    assert np.all(np.isfinite(ctl.damping)) and np.all(ctl.apparent_mass > 0)


def test_controller_reads_only_quantised_angles():
    model, data = _arm_with_wall()
    ctl = _controller(model, (20000.0, 5000.0, 20000.0, 1000.0, 1000.0, 1000.0))
    ctl.reset(data)
    ctl.step(data)
    counts = ctl.q_meas / RESOLUTION
    assert np.allclose(counts, np.rint(counts))
    assert np.all(np.abs(ctl.q_meas - data.qpos[:6]) <= RESOLUTION / 2 + 1e-12)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=6, max_size=6))
def test_encoder_quantisation_is_round_to_nearest_count(angles):
    q = np.array(angles)
    out = quantize_angles(q, RESOLUTION, np.empty(6))
    assert np.all(np.abs(out - q) <= RESOLUTION / 2 + 1e-12)
    assert np.allclose(out / RESOLUTION, np.rint(out / RESOLUTION))


def test_non_contiguous_arms_are_refused():
    model, _ = _arm_with_wall()
    arms = (ArmBinding(0, 0, 0, 0), ArmBinding(0, 7, 7, 7))
    gains = (ImpedanceGains(stiffness=(1.0,) * 6),) * 2
    with pytest.raises(SimError):
        ImpedanceController(model, arms, gains, np.ones(12), RESOLUTION)


# ---------------------------------------------------------------- compiled kernels vs plain references

unit = st.floats(-1.0, 1.0, allow_nan=False)


def _unit_quat(values):
    q = np.array(values)
    norm = np.linalg.norm(q)
    return q / norm if norm > 1e-3 else np.array([1.0, 0.0, 0.0, 0.0])


@settings(max_examples=200, deadline=None)
@given(st.lists(unit, min_size=4, max_size=4), st.lists(unit, min_size=4, max_size=4))
def test_orientation_error_matches_mujoco_subquat(a, b):
    target, quat = _unit_quat(a), _unit_quat(b)
    expected = np.zeros(3)
    mujoco.mju_subQuat(expected, target, quat)
    got = np.zeros(3)
    orientation_error(target, quat, got)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-1.5, 1.5, allow_nan=False), min_size=6, max_size=6))
def test_site_jacobian_matches_mj_jac_site(angles):
    model, data = _arm_with_wall()
    data.qpos[:6] = angles
    mujoco.mj_forward(model, data)
    site = model.site("left/ft").id
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, site)
    got = np.zeros((6, 6))
    root = model.body_rootid[model.site_bodyid[site]]
    site_jacobian(data.cdof, data.subtree_com[root], data.site_xpos[site], 0, got)
    np.testing.assert_allclose(got, np.vstack([jacp[:, :6], jacr[:, :6]]), rtol=1e-12, atol=1e-12)


def _reference_step(ctl, model, data, q_prev, qdot_prev):
    """The control law of the module docstring in plain numpy: (valve commands, encoder reading, velocity)."""
    res = ctl.resolution
    q_true = data.qpos[:6]
    q_meas = np.rint(q_true / res) * res
    alpha = 1.0 - math.exp(-2.0 * math.pi * ctl.gains[0].velocity_cutoff_hz * model.opt.timestep)
    qdot = qdot_prev * (1.0 - alpha) + (q_meas - q_prev) * (alpha * (1.0 / model.opt.timestep))
    site = ctl.arms[0].site
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, site)
    jac = np.vstack([jacp[:, :6], jacr[:, :6]])
    rot = np.zeros(3)
    site_quat = np.zeros(4)
    mujoco.mju_mat2Quat(site_quat, data.site_xmat[site])
    mujoco.mju_subQuat(rot, ctl.target_quat[0], site_quat)
    error = np.concatenate([ctl.target_pos[0] - data.site_xpos[site], data.site_xmat[site].reshape(3, 3) @ rot])
    wrench = ctl.stiffness * (error - jac @ (q_meas - q_true)) - ctl.damping * (jac @ qdot) + ctl.feedforward
    tau = jac.T @ wrench
    return quantize_command(tau / torque_limits_Nm(), np.empty(6)), q_meas, qdot


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-0.02, 0.02), min_size=6, max_size=6),
    st.lists(st.floats(-0.2, 0.2), min_size=6, max_size=6),
    st.lists(unit, min_size=4, max_size=4),
    st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
    st.lists(st.floats(-50.0, 50.0), min_size=6, max_size=6),
)
def test_impedance_step_matches_the_plain_control_law(dq, qdot0, quat, target, feedforward):
    model, data = _arm_with_wall()
    ctl = _controller(model, (20000.0, 5000.0, 20000.0, 1000.0, 1000.0, 1000.0))
    ctl.reset(data)
    data.qpos[:6] += dq
    mujoco.mj_forward(model, data)
    ctl.target_pos[0] += target
    ctl.target_quat[0] = _unit_quat(quat)
    ctl.feedforward[:] = feedforward
    ctl._qdot[:] = qdot0
    q_prev, qdot_prev = ctl.q_meas.copy(), ctl._qdot.copy()
    expected_u, expected_q, expected_qdot = _reference_step(ctl, model, data, q_prev, qdot_prev)
    ctl.step(data)
    # Encoder and velocity are element-wise maths: the same to the last bit.
    assert np.array_equal(ctl.q_meas, expected_q) and np.array_equal(ctl._qdot, expected_qdot)
    # The torque sums may round differently from BLAS: at most one D/A code apart, nearly always equal.
    np.testing.assert_allclose(data.ctrl[:6], expected_u, rtol=0, atol=2.0 / 4095 + 1e-12)


def test_misaligned_control_site_is_refused():
    xml = """<mujoco><worldbody><body><joint type="hinge"/><geom size="0.1" mass="1"/>
      <site name="s" quat="0.7071 0.7071 0 0"/></body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    with pytest.raises(SimError, match="aligned"):
        ImpedanceController(model, (ArmBinding(0, 0, 0, 0),), (ImpedanceGains((1.0,) * 6),), np.ones(6), RESOLUTION)

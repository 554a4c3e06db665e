"""Cartesian impedance of one hydraulic arm: stiffness against a wall, encoder quantisation, tracking."""

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.arm import ArmGeometry, actuators_mjcf, arm_mjcf, solve_ik
from sim.errors import SimError
from sim.hydraulics import torque_limits_Nm
from sim.impedance import ArmBinding, ImpedanceController, ImpedanceGains, quantize_angles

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

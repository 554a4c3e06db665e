"""One 6-link electro-hydraulic arm of the cell: its kinematics, inertia and MJCF, and an IK solver.

The arm is a heavy anthropomorphic 6R chain, written in a local frame whose +x is the arm's forward
direction at zero joint angles (x forward, z up):

==========  =====================  ==========  ==========
joint       axis (parent frame)    link (m)    mass (kg)
==========  =====================  ==========  ==========
j1          z  base yaw            0.35 (up)   18
j2          y  shoulder pitch      0.45        14
j3          y  elbow pitch         0.40        9
j4          x  forearm roll        0.10        4
j5          y  wrist pitch         0.08        2.5
j6          x  tool roll           0.06        1.5
==========  =====================  ==========  ==========

A gripper body (``<prefix>gripper``, 1.5 kg) sits on the tool flange. Its frame is rotated so that its −y
axis is the approach direction (the tool x axis): for the line arm this makes the gripper frame coincide
with the paper frame (y = insertion axis, z up) at the nominal pose. Names follow MuJoCo Menagerie:
every element of an arm is prefixed ``left/`` or ``right/``.

Gravity of the arm links is compensated through the actuators (``gravcomp`` + ``actuatorgravcomp``), the
model-based g(q) term of the impedance controller; the compensation therefore counts against the hydraulic
torque limits. Arm geoms are visual only (no collisions): only the line and the sleeve touch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sim.errors import SimError
from sim.hydraulics import ARM_ACTUATORS, actuator_mjcf, torque_limits_Nm, valve_time_constant_s

JOINT_NAMES = ("j1", "j2", "j3", "j4", "j5", "j6")
JOINT_AXES = ("0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0")


@dataclass(frozen=True)
class ArmGeometry:
    """Link lengths (m), link masses (kg) and passive joint properties of one arm.

    Attributes:
        lengths_m: base height, upper arm, forearm, forearm-roll link, wrist link, flange (6 values).
        masses_kg: masses of links 1..6 (6 values).
        gripper_mass_kg: mass of the gripper on the flange.
        link_radius_m: capsule radius of the drawn links.
        joint_damping_Nms: viscous damping of each joint, N·m·s/rad: the valve's flow-pressure coefficient
            makes a hydraulic joint strongly self-damped, which also keeps the 0.044° encoder from
            exciting limit cycles.
        armature_kgm2: reflected inertia of each joint's actuator and oil column, kg·m².
        friction_loss_Nm: Coulomb friction of each joint's seals, N·m. Like on the real arm, it stops the
            controller from hunting between encoder counts.
    """

    lengths_m: tuple[float, ...] = (0.35, 0.45, 0.40, 0.10, 0.08, 0.06)
    masses_kg: tuple[float, ...] = (18.0, 14.0, 9.0, 4.0, 2.5, 1.5)
    gripper_mass_kg: float = 1.5
    link_radius_m: float = 0.045
    joint_damping_Nms: tuple[float, ...] = (150.0, 150.0, 100.0, 20.0, 20.0, 10.0)
    armature_kgm2: tuple[float, ...] = (0.5, 0.5, 0.4, 0.2, 0.2, 0.1)
    friction_loss_Nm: tuple[float, ...] = (4.0, 4.0, 3.0, 6.0, 6.0, 3.0)


def _capsule_inertia(mass: float, length: float, radius: float) -> str:
    """Diagonal inertia of a solid rod along x, as an MJCF ``diaginertia`` string."""
    axial = 0.5 * mass * radius**2
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    return f"{axial:.6g} {transverse:.6g} {transverse:.6g}"


def arm_mjcf(
    prefix: str,
    base_pos: tuple[float, float, float],
    base_yaw_rad: float,
    gripper_children: str,
    geometry: ArmGeometry = ArmGeometry(),
    rgba: str = "0.85 0.55 0.15 1",
) -> str:
    """The MJCF ``<body>`` tree of one arm (needs ``<compiler angle="radian"/>``), ``gripper_children`` in the gripper.

    ``base_pos`` is the base position in the world (m), ``base_yaw_rad`` turns the arm's forward +x about
    world z. The gripper body carries a site ``<prefix>ft`` (wrist F/T sensor location, gripper frame).
    """
    g = geometry
    half = base_yaw_rad / 2.0
    quat = f"{math.cos(half):.9g} 0 0 {math.sin(half):.9g}"
    r = g.link_radius_m
    parts = [
        f'<body name="{prefix}base" pos="{base_pos[0]:.9g} {base_pos[1]:.9g} {base_pos[2]:.9g}" quat="{quat}">',
        '<geom type="cylinder" size="0.12 0.04" pos="0 0 0.04" rgba="0.3 0.3 0.3 1" '
        'contype="0" conaffinity="0" group="1" mass="0"/>',
    ]
    offsets = [
        (0.0, 0.0, 0.08),
        (0.0, 0.0, g.lengths_m[0]),
        (g.lengths_m[1], 0.0, 0.0),
        (g.lengths_m[2], 0.0, 0.0),
        (g.lengths_m[3], 0.0, 0.0),
        (g.lengths_m[4], 0.0, 0.0),
    ]
    for i, name in enumerate(JOINT_NAMES):
        length = g.lengths_m[i]
        tip = f"0 0 {length:.9g}" if i == 0 else f"{length:.9g} 0 0"
        com = f"0 0 {length / 2:.9g}" if i == 0 else f"{length / 2:.9g} 0 0"
        inertia = _capsule_inertia(g.masses_kg[i], length, r * (1.0 - 0.12 * i))
        if i == 0:
            inertia = " ".join(inertia.split()[::-1])  # rod along z: the axial term goes last
        ox, oy, oz = offsets[i]
        parts.append(f'<body name="{prefix}link{i + 1}" pos="{ox:.9g} {oy:.9g} {oz:.9g}" gravcomp="1">')
        parts.append(f'<inertial pos="{com}" mass="{g.masses_kg[i]:.9g}" diaginertia="{inertia}"/>')
        parts.append(
            f'<joint name="{prefix}{name}" type="hinge" axis="{JOINT_AXES[i]}" '
            f'damping="{g.joint_damping_Nms[i]:.9g}" armature="{g.armature_kgm2[i]:.9g}" '
            f'frictionloss="{g.friction_loss_Nm[i]:.9g}" actuatorgravcomp="true" '
            f'range="-3.05 3.05" limited="true"/>'
        )
        parts.append(
            f'<geom type="capsule" fromto="0 0 0 {tip}" size="{r * (1.0 - 0.12 * i):.6g}" '
            f'rgba="{rgba}" contype="0" conaffinity="0" group="1" mass="0"/>'
        )
    flange = g.lengths_m[5]
    # Gripper frame: -y along the tool x axis (approach), z shared with the flange frame.
    parts.append(
        f'<body name="{prefix}gripper" pos="{flange:.9g} 0 0" quat="0.707106781 0 0 0.707106781" gravcomp="1">'
    )
    parts.append(f'<inertial pos="0 -0.03 0" mass="{g.gripper_mass_kg:.9g}" diaginertia="0.004 0.003 0.004"/>')
    parts.append(
        '<geom type="box" size="0.04 0.03 0.03" pos="0 -0.01 0" rgba="0.25 0.25 0.3 1" '
        'contype="0" conaffinity="0" group="1" mass="0"/>'
    )
    parts.append(f'<site name="{prefix}ft" pos="0 0 0" size="0.01"/>')
    parts.append(gripper_children)
    parts.append("</body>")
    parts.extend("</body>" for _ in JOINT_NAMES)
    parts.append("</body>")
    return "\n".join(parts)


def actuators_mjcf(prefix: str) -> str:
    """The six valve-lag actuators of one arm (see :mod:`sim.hydraulics`)."""
    limits = torque_limits_Nm(ARM_ACTUATORS)
    tau = valve_time_constant_s()
    return "\n".join(actuator_mjcf(prefix, name, float(limits[i]), tau) for i, name in enumerate(JOINT_NAMES))


def arm_dof_addresses(model: mujoco.MjModel, prefix: str) -> np.ndarray:
    """qvel/dof addresses of the six joints of one arm, int array (6,)."""
    return np.array([model.jnt_dofadr[model.joint(f"{prefix}{n}").id] for n in JOINT_NAMES])


def arm_qpos_addresses(model: mujoco.MjModel, prefix: str) -> np.ndarray:
    """qpos addresses of the six joints of one arm, int array (6,)."""
    return np.array([model.jnt_qposadr[model.joint(f"{prefix}{n}").id] for n in JOINT_NAMES])


def solve_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    site: str,
    prefix: str,
    target_pos: np.ndarray,
    target_quat: np.ndarray,
    guess: np.ndarray,
    *,
    tolerance_m: float = 1e-7,
    iterations: int = 200,
) -> np.ndarray:
    """Joint angles (rad, (6,)) that put ``site`` at ``target_pos`` (m) with ``target_quat`` (world).

    Damped least squares on the site's 6-D pose error. Writes the solution into ``data.qpos``. Raises
    :class:`SimError` if the pose is not reached, which means the cell layout is out of the arm's reach.
    """
    qadr = arm_qpos_addresses(model, prefix)
    dadr = arm_dof_addresses(model, prefix)
    site_id = model.site(site).id
    data.qpos[qadr] = guess
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    err = np.zeros(6)
    site_quat = np.zeros(4)
    local = np.zeros(3)
    for _ in range(iterations):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err[:3] = target_pos - data.site_xpos[site_id]
        mujoco.mju_mat2Quat(site_quat, data.site_xmat[site_id])
        mujoco.mju_subQuat(local, target_quat, site_quat)
        err[3:] = data.site_xmat[site_id].reshape(3, 3) @ local  # subQuat is in the site frame
        if np.linalg.norm(err) < tolerance_m:
            return np.array(data.qpos[qadr], dtype=np.float64)
        mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
        jac = np.vstack([jacp[:, dadr], jacr[:, dadr]])
        step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), err)
        data.qpos[qadr] += step
    raise SimError(
        f"inverse kinematics of {site} did not converge (pose error {np.linalg.norm(err):.2e}); "
        "the cell layout is outside the arm's reach"
    )

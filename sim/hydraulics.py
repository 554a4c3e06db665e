"""Electro-hydraulic joint actuation of the paper's arms (Section 2): servo valve, supply pressure, D/A.

Each joint is driven through a servo valve (Tokyo Seimitsu Sokki 401F-110, bandwidth 120 Hz) fed at
10 MPa. The valve is modelled as a first-order lag with time constant ``1 / (2π·120 Hz) ≈ 1.33 ms`` using
MuJoCo's built-in ``filterexact`` actuator dynamics (exact for a zero-order-held command), so the lag is
integrated by the physics engine, not by hand. The normalised valve command ``u ∈ [-1, 1]`` maps to joint
torque ``u · τ_max`` where the torque limit follows from the supply pressure and the actuator geometry:

* shoulder/elbow joints: a double-acting cylinder of effective piston area ``A`` on a crank of moment arm
  ``r``:  ``τ_max = p_s · A · r``;
* wrist joints: a rotary vane actuator of volumetric displacement ``D`` (m³/rad):  ``τ_max = p_s · D``.

The computer writes the command through a 12-bit D/A board (CONTEC DA12-16): ``u`` is quantised to 4096
levels over [-1, 1] before it reaches the valve (:func:`quantize_command`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Hydraulic supply pressure, Pa (paper: 10 MPa).
SUPPLY_PRESSURE_PA = 10.0e6
#: Servo-valve bandwidth, Hz (paper: 401F-110, 120 Hz).
VALVE_BANDWIDTH_HZ = 120.0
#: Resolution of the D/A board writing valve commands, bits (paper: DA12-16).
DA_BITS = 12


def valve_time_constant_s(bandwidth_hz: float = VALVE_BANDWIDTH_HZ) -> float:
    """First-order lag time constant of a valve with the given -3 dB bandwidth, s: ``1 / (2π f)``."""
    return 1.0 / (2.0 * math.pi * bandwidth_hz)


@dataclass(frozen=True)
class JointActuator:
    """Geometry of one joint's hydraulic actuator.

    Attributes:
        kind: ``"cylinder"`` (linear cylinder on a crank) or ``"vane"`` (rotary vane actuator).
        area_m2: effective piston area of a cylinder, m² (unused for a vane).
        moment_arm_m: crank radius of a cylinder, m (unused for a vane).
        displacement_m3_rad: volumetric displacement of a vane, m³/rad (unused for a cylinder).
    """

    kind: str
    area_m2: float = 0.0
    moment_arm_m: float = 0.0
    displacement_m3_rad: float = 0.0

    def torque_limit_Nm(self, supply_pressure_pa: float = SUPPLY_PRESSURE_PA) -> float:
        """Largest joint torque at full supply pressure, N·m."""
        if self.kind == "cylinder":
            return supply_pressure_pa * self.area_m2 * self.moment_arm_m
        return supply_pressure_pa * self.displacement_m3_rad


def _bore(diameter_m: float) -> float:
    return math.pi * diameter_m**2 / 4.0


#: Actuators of joints 1..6 of each arm (base yaw, shoulder, elbow, forearm roll, wrist pitch, tool roll).
#: Cylinders of 40/50/40 mm bore on 80/80/70 mm cranks, vanes of 20/10/10 cm³/rad.
ARM_ACTUATORS: tuple[JointActuator, ...] = (
    JointActuator("cylinder", area_m2=_bore(0.040), moment_arm_m=0.080),  # ≈ 1005 N·m
    JointActuator("cylinder", area_m2=_bore(0.050), moment_arm_m=0.080),  # ≈ 1571 N·m
    JointActuator("cylinder", area_m2=_bore(0.040), moment_arm_m=0.070),  # ≈ 880 N·m
    JointActuator("vane", displacement_m3_rad=2.0e-5),  # 200 N·m
    JointActuator("vane", displacement_m3_rad=1.0e-5),  # 100 N·m
    JointActuator("vane", displacement_m3_rad=1.0e-5),  # 100 N·m
)


def torque_limits_Nm(
    actuators: tuple[JointActuator, ...] = ARM_ACTUATORS, supply_pressure_pa: float = SUPPLY_PRESSURE_PA
) -> np.ndarray:
    """Torque limit of each joint, N·m, shape (len(actuators),)."""
    return np.array([a.torque_limit_Nm(supply_pressure_pa) for a in actuators])


def actuator_mjcf(prefix: str, joint: str, torque_limit_Nm: float, time_constant_s: float) -> str:
    """MJCF ``<general>`` actuator: valve lag (``filterexact``), command in [-1, 1], torque ``u·τ_max``."""
    return (
        f'<general name="{prefix}{joint}_valve" joint="{prefix}{joint}" dyntype="filterexact" '
        f'dynprm="{time_constant_s:.9g}" gaintype="fixed" gainprm="{torque_limit_Nm:.9g}" '
        f'biastype="none" ctrllimited="true" ctrlrange="-1 1" forcelimited="true" '
        f'forcerange="{-torque_limit_Nm:.9g} {torque_limit_Nm:.9g}"/>'
    )


def quantize_command(u: np.ndarray, out: np.ndarray, bits: int = DA_BITS) -> np.ndarray:
    """Clip ``u`` to [-1, 1] and quantise it to ``2**bits`` levels, as the D/A board does; writes ``out``."""
    # Codes 0 .. 2**bits - 1 span [-1, 1]; like a real bipolar board, 0 itself falls between two codes.
    top = float(2**bits - 1)
    np.minimum(u, 1.0, out=out)
    np.maximum(out, -1.0, out=out)
    out += 1.0
    out *= top / 2.0
    np.rint(out, out=out)
    out *= 2.0 / top
    out -= 1.0
    return out

"""Can the cell be built for a line type? The start pose and the arms' reach, checked before any job runs.

First the start pose (:func:`sim.cell.check_start_pose`, which :func:`sim.cell.build_cell` applies too): the
clamp is placed from the small-deflection sag and the line starts straight, so a line that sags more than a
few mm is still swinging after the settle (its first mode is ``(β₁L)² √(g / (8 sag)) / 2π``: 1.7 Hz for
129 mm, barely damped) and its tip does not start at the entrance — it ended "escaped" at 0 s. The bound
(3.1 mm by default) is :func:`sim.cell.max_start_sag_m`; :func:`sim.cell.start_error_m` derives and
records the measurements behind it. It is far below what the arm reaches (below), which is kept as a second
rule for configurations that allow more sag.

:func:`sim.cell.build_cell` raises the clamp of the line arm by the line's gravity sag so that the sagged tip
touches the sleeve entrance (``z = z_offset + q·g·L⁴ / (8·EI)``, ``L`` = sleeve length + the line left
outside). Both arm bases sit at a fixed horizontal distance from their gripper, so the *only* thing a line
type changes in the arms' inverse kinematics is that height: a soft, heavy or long line (small EI, large
density, long sleeve) puts the clamp above what the line arm reaches, and the IK does not converge. The
sleeve arm's target does not depend on the line type at all.

:func:`check_buildable` therefore solves the line arm's IK alone (no line, no sleeve: a small model that
compiles in milliseconds) at the extremes of every start pose the product uses: the corners of
:data:`sim.conditions.CONDITION_LIMITS`, which contain the paper conditions 1-3, every jittered start (the
jitter is clipped to those limits) and every sweep grid point. The largest reachable clamp height is found
once per cell configuration by bisection on the same IK, and turned into the range of each line field that
would work, so the error names the fields and what to change.
"""

from __future__ import annotations

import itertools
import math
from functools import lru_cache

import mujoco
import numpy as np

from sim.arm import ArmGeometry, arm_mjcf, solve_ik
from sim.cell import (
    ARM_REACH_M,
    BASE_HEIGHT_M,
    IK_GUESS,
    SAG_FIELDS,
    CellConfig,
    check_start_pose,
    gravity_sag_m,
    sag_field_ranges,
)
from sim.conditions import CONDITION_LIMITS, InitialCondition
from sim.errors import InvalidParameterError, SimError
from sim.line_model import discretise
from sim.line_type import LineType

#: Smallest diametral clearance the cell simulates, mm. The line–bore contact ramps its force over 0.5 mm
#: of penetration (``sim.line_model.CONTACT_SOLIMP``), so a fit tighter than 10 µm is the same contact as
#: an interference fit, and tighter than any compression sleeve is machined; ``LineType`` itself only
#: needs > 0, so lines stored before this rule still load.
MIN_CLEARANCE_MM = 0.01
#: The line fields the clamp height depends on (the message names them all; any one can fix it).
REACH_FIELDS = SAG_FIELDS
#: Bisection resolution of the largest reachable sag, m (0.1 mm: far below any line-type tolerance).
SAG_RESOLUTION_M = 1e-4
#: Margin kept below the largest reachable sag, m: the full cell's IK starts from the same guess but in
#: a bigger model, and a pose right at the edge of the workspace is near-singular.
SAG_MARGIN_M = 5e-3
_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def start_pose_corners() -> list[InitialCondition]:
    """The four (x, z) corners of :data:`CONDITION_LIMITS` (roll does not move the line arm's target)."""
    x, z = CONDITION_LIMITS["x_offset_mm"], CONDITION_LIMITS["z_offset_mm"]
    return [InitialCondition(x_offset_mm=sx * x, z_offset_mm=sz * z) for sx, sz in itertools.product((-1, 1), (-1, 1))]


def clamp_geometry(line: LineType, config: CellConfig) -> tuple[float, float]:
    """``(clamp_to_tip_m, sag_m)`` exactly as :func:`sim.cell.build_cell` computes them.

    Raises :class:`InvalidParameterError` (``outer_diameter_mm``) when the line cannot be discretised.
    """
    disc = discretise(line, line.sleeve_length_m + config.line_outside_length_m, config.max_line_vertices)
    return disc.length_m + line.radius_m, gravity_sag_m(line, disc.length_m)


class _LineArm:
    """The line arm alone, placed like :func:`sim.cell.cell_mjcf` places it relative to its clamp target."""

    def __init__(self, clamp_y_m: float) -> None:
        base = (0.0, clamp_y_m + ARM_REACH_M, BASE_HEIGHT_M)
        arm = arm_mjcf("left/", base, -math.pi / 2, "", ArmGeometry())
        xml = f'<mujoco><compiler angle="radian"/><worldbody>{arm}</worldbody></mujoco>'
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)

    def reaches(self, target: np.ndarray) -> bool:
        try:
            solve_ik(self.model, self.data, "left/ft", "left/", target, _IDENTITY_QUAT, IK_GUESS)
        except SimError:
            return False
        return True


def _reaches_all(arm: _LineArm, clamp_y_m: float, sag_m: float) -> bool:
    return all(
        arm.reaches(np.array([c.x_offset_mm / 1000.0, clamp_y_m, c.z_offset_mm / 1000.0 + sag_m]))
        for c in start_pose_corners()
    )


@lru_cache(maxsize=1)
def max_reachable_sag_m() -> float:
    """Largest line sag, m, for which the line arm reaches every start-pose corner (minus :data:`SAG_MARGIN_M`).

    The arm is placed relative to its clamp (:func:`sim.cell.cell_mjcf`; no :class:`CellConfig` field moves
    it), so the result depends on neither the line nor the configuration. Computed once per process by bisection on the IK (about 20 solves). Raises :class:`SimError` if even a rigid line
    (no sag) is out of reach, which would be a broken cell configuration, not a bad line type.
    """
    clamp_y = 0.2  # any y: the base moves with the clamp
    arm = _LineArm(clamp_y)
    low, high = 0.0, 2.0  # 2 m is beyond the arm's 1.4 m of links
    if not _reaches_all(arm, clamp_y, low):
        raise SimError("the line arm does not reach the sleeve entrance even for a rigid line")
    while high - low > SAG_RESOLUTION_M:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _reaches_all(arm, clamp_y, middle) else (low, middle)
    return max(low - SAG_MARGIN_M, 0.0)


def check_buildable(line: LineType, config: CellConfig | None = None) -> None:
    """Raise :class:`InvalidParameterError` unless the cell can be built for ``line`` at every start pose.

    Also refuses a clearance below :data:`MIN_CLEARANCE_MM` (field ``clearance_mm``).

    Covers the paper conditions 1-3, their jittered starts and any condition within
    :data:`CONDITION_LIMITS` (see the module docstring). The error's ``field`` is the one the user most
    likely meant (``sleeve_length_mm``) and its message and ``allowed`` name all of :data:`REACH_FIELDS`
    with the value of each that would work; both the start-pose and the reach rule do so. Measured: 28 µs
    per accepted line once :func:`max_reachable_sag_m` is cached (0.18 s for the first call in a process,
    the bisection), 97 µs per refused one (the start-pose limit's bisection is plain arithmetic).
    """
    config = config or CellConfig()
    if line.clearance_mm < MIN_CLEARANCE_MM:
        raise InvalidParameterError(
            "clearance_mm",
            f"{line.clearance_mm:g} mm is below what the line-bore contact resolves",
            allowed=f"[{MIN_CLEARANCE_MM:g}, {line.outer_diameter_mm / 2:g}) mm",
        )
    _, sag = clamp_geometry(line, config)
    check_start_pose(line, sag, config)  # the stricter rule (3.1 mm by default), and it needs no IK
    limit = max_reachable_sag_m()
    if sag <= limit:
        return
    raise InvalidParameterError(
        "sleeve_length_mm",
        f"the line sags {sag * 1000:.0f} mm under its own weight over a {line.sleeve_length_mm:g} mm sleeve "
        f"(EI {line.bending_stiffness_Nm2:g} N·m², {line.linear_density_kg_m:g} kg/m); the line arm reaches "
        f"at most {limit * 1000:.0f} mm of sag, so the cell cannot be built "
        f"(fields: {', '.join(REACH_FIELDS)})",
        allowed=sag_field_ranges(line, config, limit),
    )

"""The sleeve: a hollow tube of box geoms with a short chamfer (bell mouth) at its entrance.

Sleeve frame (paper axes): origin at the centre of the entrance plane, the bore runs along −y from
``y = 0`` to ``y = −L`` (the line moves in −y into it), x lateral, z up. The bore is a regular polygon of
:data:`N_STAVES` flat staves whose inscribed radius is the LineType's ``sleeve_inner_radius_m``
(line radius + half the diametral clearance). The first :data:`CHAMFER_DEPTH_M` of the sleeve is a
conical mouth opening by :data:`CHAMFER_RADIAL_M` at :data:`CHAMFER_ANGLE_RAD` to the axis: it guides a
line tip that arrives a few mm off-axis into the bore instead of stopping it on a sharp rim, as the
lead-in of a real compression sleeve does.
"""

from __future__ import annotations

import math

import numpy as np

from sim.line_model import CONTACT_BIT, CONTACT_SOLIMP, CONTACT_SOLREF
from sim.line_type import LineType

N_STAVES = 16
WALL_THICKNESS_M = 0.004
CHAMFER_RADIAL_M = 0.002
CHAMFER_ANGLE_RAD = math.radians(30.0)
CHAMFER_DEPTH_M = CHAMFER_RADIAL_M / math.tan(CHAMFER_ANGLE_RAD)
SLEEVE_MASS_KG = 0.35


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _stave(
    name: str,
    centre: np.ndarray,
    x_axis: np.ndarray,
    y_axis: np.ndarray,
    half: tuple[float, float, float],
    friction: float,
    rgba: str,
) -> str:
    return (
        f'<geom name="{name}" type="box" size="{half[0]:.9g} {half[1]:.9g} {half[2]:.9g}" '
        f'pos="{_fmt(centre)}" xyaxes="{_fmt(x_axis)} {_fmt(y_axis)}" friction="{friction:.9g} 0.005 0.0001" '
        f'contype="{CONTACT_BIT}" conaffinity="{CONTACT_BIT}" condim="3" solref="{CONTACT_SOLREF}" '
        f'solimp="{CONTACT_SOLIMP}" '
        f'rgba="{rgba}" '
        f'mass="0"/>'
    )


def sleeve_geoms_mjcf(line: LineType, prefix: str = "right/", rgba: str = "0.75 0.75 0.8 0.55") -> str:
    """Geoms, inertia and entrance site of the sleeve, in the sleeve frame, for the sleeve body."""
    r_in = line.sleeve_inner_radius_m
    length = line.sleeve_length_m
    t = WALL_THICKNESS_M
    bore_len = length - CHAMFER_DEPTH_M
    y_axis = np.array([0.0, 1.0, 0.0])
    out = [
        f'<inertial pos="0 {-length / 2:.9g} 0" mass="{SLEEVE_MASS_KG}" diaginertia="4e-4 1e-4 4e-4"/>',
        f'<site name="{prefix}tcp" pos="0 0 0" size="0.004" rgba="0 1 0 1"/>',
        f'<site name="{prefix}sleeve_end" pos="0 {-length:.9g} 0" size="0.004" rgba="1 0 0 1"/>',
    ]
    for i in range(N_STAVES):
        theta = 2.0 * math.pi * i / N_STAVES
        radial = np.array([math.cos(theta), 0.0, math.sin(theta)])
        tangential = np.array([-math.sin(theta), 0.0, math.cos(theta)])
        half_w = (r_in + t) * math.tan(math.pi / N_STAVES) * 1.02
        centre = radial * (r_in + t / 2.0) + y_axis * (-CHAMFER_DEPTH_M - bore_len / 2.0)
        out.append(
            _stave(
                f"{prefix}sleeve_bore{i}",
                centre,
                tangential,
                y_axis,
                (half_w, bore_len / 2.0, t / 2.0),
                line.friction,
                rgba,
            )
        )
        # Chamfer stave: inner face from (r_in, -depth) to (r_in + c, 0) in (radial, y).
        along = CHAMFER_RADIAL_M * radial + CHAMFER_DEPTH_M * y_axis
        face_len = float(np.linalg.norm(along))
        along /= face_len
        outward = (CHAMFER_DEPTH_M * radial - CHAMFER_RADIAL_M * y_axis) / face_len
        face_mid = radial * (r_in + CHAMFER_RADIAL_M / 2.0) + y_axis * (-CHAMFER_DEPTH_M / 2.0)
        half_wc = (r_in + CHAMFER_RADIAL_M + t) * math.tan(math.pi / N_STAVES) * 1.02
        out.append(
            _stave(
                f"{prefix}sleeve_mouth{i}",
                face_mid + outward * (t / 2.0),
                tangential,
                along,
                (half_wc, face_len / 2.0 + 0.0005, t / 2.0),
                line.friction,
                rgba,
            )
        )
    return "\n".join(out)

"""What an episode reads from the physics after every 1 kHz step, as compiled kernels (no Python per value).

:func:`read_step` turns the data's arrays into the handful of numbers the observation and the event checks
need (positions in m, world frame unless stated; the sleeve-entrance frame is the sleeve site's frame:
origin at the entrance centre, y its axis pointing out of the mouth). The arithmetic is term for term the
plain-float formulas it replaced, so the observations are unchanged to the last bit.
:func:`all_finite` is the NaN/Inf test of the state, :func:`sound_state` adds MuJoCo's instability warnings, and
:func:`sense_and_read` is everything an episode computes after ``mj_step``: the F/T sample, the soundness test
and the readout, in one call (each Python-to-compiled call costs about as much as these kernels' maths).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.ft_sensor import clamp_sample

#: Entries of the array :func:`read_step` writes.
TIP_X, TIP_Y, TIP_Z = 0, 1, 2  # physical line end in the sleeve-entrance frame, m
ROLL = 3  # sleeve roll about x, rad
ENTRANCE_DISTANCE = 4  # sensor origin to the entrance plane along the sensor's −y axis, m (NaN if unknown)
CAP_U, CAP_W = 5, 6  # end-cap centre (the tip vertex) off the sleeve axis, along its x and z, m
SPEED_SQ = 7  # sum of squared line-vertex speeds, (m/s)²
SPEED_MAX = 8  # largest |vertex velocity component|, m/s (NaN if any is NaN)
FORCE = 9  # magnitude of the sensed force, N
N_READOUT = 10


@njit(cache=True, nogil=True)
def read_step(
    tip_pair: np.ndarray,
    sleeve_pos: np.ndarray,
    sleeve_mat: np.ndarray,
    sensor_pos: np.ndarray,
    sensor_y_axis: np.ndarray,
    line_speed: np.ndarray,
    wrench: np.ndarray,
    radius_m: float,
    out: np.ndarray,
) -> None:
    """Fill ``out`` (:data:`N_READOUT`,) from one step's state (returning it would cost a numba boxing).

    ``tip_pair`` (6,): the tip vertex and its neighbour, world, m. ``sleeve_pos`` (3,) / ``sleeve_mat`` (9,):
    the sleeve entrance site's position and row-major rotation. ``sensor_pos`` (3,) / ``sensor_y_axis`` (3,):
    the F/T sensor origin and its y axis, world. ``line_speed`` (3·vertices,) the line's slide-joint
    velocities, m/s. ``wrench`` (6,) the sensed wrench (N, N·m). ``radius_m`` the line radius.
    """
    tx, ty, tz, nx, ny, nz = tip_pair[0], tip_pair[1], tip_pair[2], tip_pair[3], tip_pair[4], tip_pair[5]
    ex, ey, ez = sleeve_pos[0], sleeve_pos[1], sleeve_pos[2]
    f00, f01, f02 = sleeve_mat[0], sleeve_mat[1], sleeve_mat[2]
    f10, f11, f12 = sleeve_mat[3], sleeve_mat[4], sleeve_mat[5]
    f20, f21, f22 = sleeve_mat[6], sleeve_mat[7], sleeve_mat[8]
    # Roll about x: angle of the sleeve's y axis (column 1) in the y-z plane.
    out[ROLL] = math.atan2(f21, f11)
    rx, ry, rz = tx - nx, ty - ny, tz - nz
    edge = math.sqrt(rx * rx + ry * ry + rz * rz)
    if edge < 1e-12:  # noqa: PLR1730 (a degenerate edge; NaN must pass through, as with max(edge, 1e-12))
        edge = 1e-12
    scale = radius_m / edge
    # The physical end lies one radius beyond the tip vertex along the last edge.
    px, py, pz = tx + rx * scale - ex, ty + ry * scale - ey, tz + rz * scale - ez
    out[TIP_X] = px * f00 + py * f10 + pz * f20
    out[TIP_Y] = px * f01 + py * f11 + pz * f21
    out[TIP_Z] = px * f02 + py * f12 + pz * f22
    # Where the sensor's −y axis (along the clamped line) crosses the entrance plane (normal: the sleeve
    # axis), so the moment moves along the sensor frame's own y axis: t = (s − e)·n / (y_s·n).
    s01, s11, s21 = sensor_y_axis[0], sensor_y_axis[1], sensor_y_axis[2]
    along = s01 * f01 + s11 * f11 + s21 * f21
    offset = (sensor_pos[0] - ex) * f01 + (sensor_pos[1] - ey) * f11 + (sensor_pos[2] - ez) * f21
    out[ENTRANCE_DISTANCE] = offset / along if along > 0.1 else math.nan
    # Centre of the end cap (the tip vertex): inside the bore it is within half the clearance of the axis.
    cx, cy, cz = tx - ex, ty - ey, tz - ez
    out[CAP_U] = cx * f00 + cy * f10 + cz * f20
    out[CAP_W] = cx * f02 + cy * f12 + cz * f22
    speed_sq = 0.0
    speed_max = 0.0
    for v in line_speed:
        speed_sq += v * v
        if math.isnan(v):
            speed_max = math.nan
        elif abs(v) > speed_max:
            speed_max = abs(v)
    out[SPEED_SQ] = speed_sq
    out[SPEED_MAX] = speed_max
    out[FORCE] = math.sqrt(wrench[0] * wrench[0] + wrench[1] * wrench[1] + wrench[2] * wrench[2])


@njit(cache=True, nogil=True)
def all_finite(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every entry of both 1-D arrays is finite (no NaN, no ±Inf)."""
    for x in a:
        if not math.isfinite(x):
            return False
    for x in b:  # noqa: SIM110 (numba compiles plain loops, not generator expressions)
        if not math.isfinite(x):
            return False
    return True


@njit(cache=True, nogil=True)
def sound_state(qacc: np.ndarray, qpos: np.ndarray, warnings: np.ndarray, watched: np.ndarray, baseline: int) -> bool:
    """Whether the state is finite (:func:`all_finite`) and MuJoCo's ``watched`` warning counters (indices into
    ``warnings``, the data's per-warning counts) still sum to ``baseline``: one call per step for both tests."""
    if not all_finite(qacc, qpos):
        return False
    count = 0
    for i in watched:
        count += warnings[i]
    return count == baseline


@njit(cache=True, nogil=True)
def sense_and_read(
    efc_force: np.ndarray,
    clamp_rows: np.ndarray,
    noise_row: int,
    warning_baseline: int,
    clamp0: np.ndarray,
    clamp1: np.ndarray,
    sensor_frame: np.ndarray,
    true_wrench: np.ndarray,
    noise: np.ndarray,
    alpha: float,
    lsb: np.ndarray,
    top: np.ndarray,
    filtered: np.ndarray,
    reading: np.ndarray,
    tare: np.ndarray,
    output: np.ndarray,
    qacc: np.ndarray,
    qpos: np.ndarray,
    warnings: np.ndarray,
    watched: np.ndarray,
    tip_pair: np.ndarray,
    sleeve_pos: np.ndarray,
    sleeve_mat: np.ndarray,
    sensor_pos: np.ndarray,
    sensor_y_axis: np.ndarray,
    line_speed: np.ndarray,
    wrench: np.ndarray,
    radius_m: float,
    out: np.ndarray,
) -> bool:
    """One step's sensing after ``mj_step``; returns :func:`sound_state` of ``qacc``, ``qpos``, ``warnings``,
    ``watched`` and ``warning_baseline``.

    First :func:`sim.ft_sensor.clamp_sample` (``efc_force`` … ``true_wrench`` and ``noise``, ``noise_row``,
    ``alpha`` … ``output``, i.e. :attr:`sim.ft_sensor.FTSensor.sample_state`), then :func:`read_step` on
    ``tip_pair`` … ``out`` with ``wrench`` the sensor's ``output``. The arguments after ``warning_baseline``
    are arrays written only in place, so a caller binds them once.
    """
    clamp_sample(
        efc_force, clamp_rows, clamp0, clamp1, sensor_frame, true_wrench, noise, noise_row, alpha, lsb, top,
        filtered, reading, tare, output,
    )  # fmt: skip
    read_step(tip_pair, sleeve_pos, sleeve_mat, sensor_pos, sensor_y_axis, line_speed, wrench, radius_m, out)
    return sound_state(qacc, qpos, warnings, watched, warning_baseline)

"""Wrist force/torque sensor of the line arm (paper: Nitta USF-4520A-150 read by a 12-bit A/D board).

Signal chain per 1 ms sample, all in the sensor frame, which is the paper frame at the nominal pose
(y = insertion axis, x lateral, z up; origin at the line clamp):

1. true wrench (:func:`clamp_wrench`): what the line transmits to the gripper through the clamp, i.e.
   the constraint forces of the two clamp equalities, with the moment about the clamp point, rotated into
   the sensor frame. (MuJoCo's ``force``/``torque`` sensors are built from ``cfrc_ext``, which in MuJoCo
   4.0.1 does not include flex contacts or flex equalities, so the sensor reads the constraint solution
   directly.) After taring away the line's weight this is the wrench the sleeve exerts on the line
   (plus the line's small inertial and changing-support terms, as on the real sensor). The tip lies at
   r = (0, −L, 0) from the clamp, so a wall pushing the tip towards −x gives Fx < 0 and
   Mz = (r × F)_z = L·Fx < 0; pushing it down gives Fz < 0 and Mx = −L·Fz > 0;
2. additive Gaussian noise (strain-gauge amplifier noise), σ per channel;
3. first-order low-pass (anti-alias filter) at ``cutoff_hz``;
4. 12-bit A/D over ±``force_range_N`` / ±``moment_range_Nm`` (values beyond the range clip);
5. tare: the mean reading over the end of the settling period is subtracted (removes the weight of the
   gripper and the line, as zeroing a real sensor does).

Noise is drawn from a :class:`numpy.random.Generator` in blocks so the per-step cost stays small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numba import njit

#: Samples of noise drawn at a time.
_NOISE_BLOCK = 4096


@dataclass(frozen=True)
class FTSensorConfig:
    """Parameters of the wrist F/T sensor.

    Attributes:
        force_range_N: full scale of each force channel, ±N.
        moment_range_Nm: full scale of each moment channel, ±N·m.
        adc_bits: A/D resolution, bits (paper: 12).
        force_noise_N: noise standard deviation of each force channel, N.
        moment_noise_Nm: noise standard deviation of each moment channel, N·m.
        cutoff_hz: low-pass cutoff, Hz.
    """

    force_range_N: float = 150.0
    moment_range_Nm: float = 15.0
    adc_bits: int = 12
    force_noise_N: float = 0.05
    moment_noise_Nm: float = 0.004
    cutoff_hz: float = 30.0

    def lsb(self) -> np.ndarray:
        """Quantisation step of each channel (Fx, Fy, Fz [N], Mx, My, Mz [N·m]), shape (6,)."""
        levels = 2**self.adc_bits
        f, m = 2 * self.force_range_N / levels, 2 * self.moment_range_Nm / levels
        return np.array([f, f, f, m, m, m])

    def full_scale(self) -> np.ndarray:
        return np.array([self.force_range_N] * 3 + [self.moment_range_Nm] * 3)


def clamp_constraint_rows(model: mujoco.MjModel, data: mujoco.MjData, names: tuple[str, str]) -> np.ndarray:
    """``efc`` rows (2, 3) of the two clamp ``connect`` equalities, after a forward pass on ``data``.

    Equality rows come first in MuJoCo's constraint list and are always active, so they do not move.
    """
    rows = []
    for name in names:
        eq = model.equality(name).id
        hit = np.flatnonzero(
            (data.efc_type[: data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (data.efc_id[: data.nefc] == eq)
        )
        rows.append(hit[:3])
    return np.array(rows)


@njit(cache=True, nogil=True)
def clamp_wrench(
    efc_force: np.ndarray,
    rows: np.ndarray,
    point0: np.ndarray,
    point1: np.ndarray,
    frame: np.ndarray,
    out: np.ndarray,
) -> np.ndarray:
    """Wrench (6,) the line exerts on the gripper at the clamp, about clamp point 0, in ``frame``; writes ``out``.

    ``efc_force`` is the data's constraint force array (read it from the data every step: MuJoCo
    reallocates it), ``rows`` (6,) int the efc rows of the two clamp connects in order (world-frame forces
    on the line vertices, x y z of connect 0 then of connect 1), ``point0``/``point1`` (3,) the world
    positions of the two clamped vertices, m, ``frame`` the sensor's 3x3 world-from-sensor rotation (rows as
    in ``site_xmat``). Rows beyond the array (no constraint solution) give NaN.
    """
    for row in rows:
        if row >= efc_force.shape[0]:  # no constraint solution (MuJoCo reset a diverged state): unknown
            out[:] = np.nan
            return out
    # Constraint forces act on the line vertices; the line pushes the gripper with the opposite.
    f0x, f0y, f0z = efc_force[rows[0]], efc_force[rows[1]], efc_force[rows[2]]
    f1x, f1y, f1z = efc_force[rows[3]], efc_force[rows[4]], efc_force[rows[5]]
    rx, ry, rz = point1[0] - point0[0], point1[1] - point0[1], point1[2] - point0[2]
    world = (
        -(f0x + f1x),
        -(f0y + f1y),
        -(f0z + f1z),
        -(ry * f1z - rz * f1y),
        -(rz * f1x - rx * f1z),
        -(rx * f1y - ry * f1x),
    )
    # Into the sensor frame: each 3-vector times the rotation, v_sensor = v_world · R.
    for half in range(2):
        for j in range(3):
            out[3 * half + j] = (
                world[3 * half] * frame[0, j] + world[3 * half + 1] * frame[1, j] + world[3 * half + 2] * frame[2, j]
            )
    return out


@njit(cache=True, nogil=True)
def _sensor_step(
    true_wrench: np.ndarray,
    noise: np.ndarray,
    sample: int,
    alpha: float,
    lsb: np.ndarray,
    top: np.ndarray,
    filtered: np.ndarray,
    reading: np.ndarray,
    tare: np.ndarray,
    output: np.ndarray,
) -> None:
    """One sample of the chain (module docstring, steps 2-5) on (6,) arrays, in place.

    ``noise[sample]`` the noise of this sample (N, N·m), ``alpha`` the low-pass coefficient, ``lsb`` and ``top``
    the A/D step and full scale per channel; ``filtered`` (the filter state) and ``reading`` (the raw A/D
    value) are updated, ``output`` = ``reading`` − ``tare``.
    """
    for i in range(6):
        noisy = true_wrench[i] + noise[sample, i]
        state = filtered[i] + (noisy - filtered[i]) * alpha
        filtered[i] = state
        value = np.rint(state / lsb[i]) * lsb[i]
        if value > top[i]:  # noqa: PLR1730 (NaN must pass through, as with np.minimum; min() may not)
            value = top[i]
        if value < -top[i]:  # noqa: PLR1730
            value = -top[i]
        reading[i] = value
        output[i] = value - tare[i]


@njit(cache=True, nogil=True)
def clamp_sample(
    efc_force: np.ndarray,
    rows: np.ndarray,
    point0: np.ndarray,
    point1: np.ndarray,
    frame: np.ndarray,
    true_wrench: np.ndarray,
    noise: np.ndarray,
    sample: int,
    alpha: float,
    lsb: np.ndarray,
    top: np.ndarray,
    filtered: np.ndarray,
    reading: np.ndarray,
    tare: np.ndarray,
    output: np.ndarray,
) -> None:
    """:func:`clamp_wrench` into ``true_wrench``, then one sample of the chain on it (``noise[sample]``; the
    other arguments are :attr:`FTSensor.sample_state`): for a caller that compiles it into its own per-step
    kernel, which then draws ``sample`` from :meth:`FTSensor.take_sample`."""
    clamp_wrench(efc_force, rows, point0, point1, frame, true_wrench)
    _sensor_step(true_wrench, noise, sample, alpha, lsb, top, filtered, reading, tare, output)


class FTSensor:
    """Stateful sensor model: feed the true wrench every step, read the processed wrench.

    ``timestep_s`` is the sample period, s; ``rng`` supplies the noise.
    """

    def __init__(self, config: FTSensorConfig, timestep_s: float, rng: np.random.Generator) -> None:
        self.config = config
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * config.cutoff_hz * timestep_s)
        self._lsb = config.lsb()
        self._top = config.full_scale()
        self._sigma = np.array([config.force_noise_N] * 3 + [config.moment_noise_Nm] * 3)
        self._rng = rng
        self._noise = np.zeros((_NOISE_BLOCK, 6))
        self._next = _NOISE_BLOCK
        self._filtered = np.zeros(6)
        self._reading = np.zeros(6)
        self._tare = np.zeros(6)
        self._tare_sum = np.zeros(6)
        self._tare_count = 0
        self.output = np.zeros(6)
        #: What :func:`clamp_sample` takes after ``true_wrench``, sample index aside: (noise, alpha, lsb, top,
        #: filtered, reading, tare, output). The arrays are only ever written in place, so it can be bound once.
        self.sample_state = (
            self._noise,
            self._alpha,
            self._lsb,
            self._top,
            self._filtered,
            self._reading,
            self._tare,
            self.output,
        )

    def reset(self, rng: np.random.Generator, true_wrench: np.ndarray) -> None:
        """Start from the filter at rest on ``true_wrench`` (6,) with no tare."""
        self._rng = rng
        self._next = _NOISE_BLOCK
        self._filtered[:] = true_wrench
        self._tare[:] = 0.0
        self._tare_sum[:] = 0.0
        self._tare_count = 0
        self.output[:] = 0.0

    def update(self, true_wrench: np.ndarray) -> np.ndarray:
        """Process one sample of the true wrench (6,); returns the tared reading (a view, do not keep)."""
        sample = self.take_sample()
        _sensor_step(
            true_wrench, self._noise, sample, self._alpha, self._lsb, self._top, self._filtered, self._reading,
            self._tare, self.output,
        )  # fmt: skip
        return self.output

    def take_sample(self) -> int:
        """The noise row of the next sample, drawing a new block when this one is used up; a caller running the
        chain itself (:func:`clamp_sample` with :attr:`sample_state`) takes one per sample."""
        if self._next == _NOISE_BLOCK:
            self._refill()
        sample = self._next
        self._next = sample + 1
        return sample

    _STATE = ("_noise", "_filtered", "_reading", "_tare", "_tare_sum", "output")

    def snapshot(self) -> dict[str, Any]:
        """The chain's whole state (filter, readings, tare, the noise block and the generator's position), for
        :meth:`restore`."""
        state: dict[str, Any] = {name: getattr(self, name).copy() for name in self._STATE}
        state.update(
            rng=self._rng, rng_state=self._rng.bit_generator.state, next=self._next, tare_count=self._tare_count
        )
        return state

    def restore(self, snapshot: dict[str, Any]) -> None:
        """Return to a :meth:`snapshot` of this sensor: the next samples are those that followed it (in place:
        the arrays of :attr:`sample_state` keep their identity)."""
        for name in self._STATE:
            getattr(self, name)[...] = snapshot[name]
        self._rng = snapshot["rng"]
        self._rng.bit_generator.state = snapshot["rng_state"]
        self._next = snapshot["next"]
        self._tare_count = snapshot["tare_count"]

    def _refill(self) -> None:
        """Draw the next block of noise samples."""
        self._rng.standard_normal(out=self._noise)
        self._noise *= self._sigma
        self._next = 0

    def accumulate_tare(self) -> None:
        """Add the current raw reading to the tare average (call during settling)."""
        self._tare_sum += self._reading
        self._tare_count += 1

    def apply_tare(self) -> None:
        """Zero the sensor on the accumulated average; later readings are relative to it."""
        if self._tare_count:
            self._tare[:] = self._tare_sum / self._tare_count
        self.output[:] = self._reading - self._tare

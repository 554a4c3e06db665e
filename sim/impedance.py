"""Cartesian impedance control of one hydraulic arm at 1 kHz (the paper's continuous controller, Fig. 5).

Control law for a control point (site) with pose error ``e = (x_c − x, log(R_c Rᵀ))`` in the world frame:

    F = K e − D v + F_ff,        τ = Jᵀ F,        u = quantize₁₂(τ / τ_max)

* K: target stiffness per axis (N/m for x, y, z; N·m/rad for rotations about x, y, z).
* Target mass per axis: the arm keeps its own task-space inertia (no inertia shaping, which would need
  force feedback through the slow, noisy sensor): ``m_i = 1 / (J M⁻¹ Jᵀ)_ii`` is computed at reset and
  reported as :attr:`ImpedanceController.apparent_mass`.
* D: target damping per axis, ``D_i = 2 ζ √(K_i m_i)`` from the damping ratio ζ.
* Gravity compensation: the arm links' weight is cancelled through the actuators by MuJoCo
  (``actuatorgravcomp``, see :mod:`sim.arm`); the known payload (line or sleeve) is cancelled by the
  feed-forward wrench ``F_ff``.
* Measurement: what the controller reads is the encoder angle quantised to 0.044° (paper: R-10 through an
  up/down counter). Pose error is corrected to first order for the quantisation, ``x ≈ x_true + J (q̂ − q)``;
  velocity is the finite difference of the quantised angles through a first-order low-pass.
* The torque command goes through the 12-bit D/A of :mod:`sim.hydraulics`; the valve lag and the torque
  limit are then applied by the MuJoCo actuators.

The per-step work is a handful of preallocated-array operations (no allocation per step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sim.errors import SimError
from sim.hydraulics import DA_BITS


@dataclass(frozen=True)
class ImpedanceGains:
    """Target impedance of one arm.

    Attributes:
        stiffness: K per axis (x, y, z in N/m; rotations about x, y, z in N·m/rad), 6 values.
        damping_ratio: ζ of every axis.
        velocity_cutoff_hz: low-pass cutoff of the encoder velocity estimate, Hz.
    """

    stiffness: tuple[float, float, float, float, float, float]
    damping_ratio: float = 0.5
    velocity_cutoff_hz: float = 20.0


def quantize_angles(q: np.ndarray, resolution_rad: float, out: np.ndarray) -> np.ndarray:
    """Encoder reading of joint angles ``q`` (rad): the nearest multiple of ``resolution_rad``."""
    np.divide(q, resolution_rad, out=out)
    np.rint(out, out=out)
    out *= resolution_rad
    return out


@dataclass(frozen=True)
class ArmBinding:
    """Where one arm lives in the model: control site id, first qpos / dof / actuator address of its 6 joints."""

    site: int
    qpos: int
    dof: int
    act: int


class ImpedanceController:
    """Cartesian impedance controllers of several arms, evaluated together (see module docstring).

    Each arm has its own gains, targets and feed-forward; the arms are stacked into one vector of
    ``6 · n_arms`` joints so that the per-step numpy work does not grow with the number of arms. The arms'
    joints must occupy one contiguous block of qpos, dofs and actuators, in the order given (the cell
    builds them so). ``torque_limit`` ((6·n_arms,), N·m) scales torques to valve commands.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        arms: tuple[ArmBinding, ...],
        gains: tuple[ImpedanceGains, ...],
        torque_limit: np.ndarray,
        encoder_resolution_rad: float,
    ) -> None:
        n = 6 * len(arms)
        q0, d0, a0 = arms[0].qpos, arms[0].dof, arms[0].act
        for k, arm in enumerate(arms):
            if (arm.qpos, arm.dof, arm.act) != (q0 + 6 * k, d0 + 6 * k, a0 + 6 * k):
                raise SimError(
                    "impedance control needs the arms' joints in one contiguous block "
                    "(qpos, dofs and actuators in arm order)"
                )
        self.model = model
        self.arms = arms
        self.gains = gains
        self._q = slice(q0, q0 + n)
        self._dofs = [slice(arm.dof, arm.dof + 6) for arm in arms]
        self._ctrl = slice(a0, a0 + n)
        self.stiffness = np.concatenate([np.asarray(g.stiffness, dtype=float) for g in gains])
        self.resolution = encoder_resolution_rad
        self._inv_limit = 1.0 / np.asarray(torque_limit, dtype=float)
        dt = model.opt.timestep
        self._alpha = np.concatenate(
            [np.full(6, 1.0 - math.exp(-2.0 * math.pi * g.velocity_cutoff_hz * dt)) for g in gains]
        )
        self._inv_dt = 1.0 / dt
        self.apparent_mass = np.ones(n)
        self.damping = np.zeros(n)
        # Per-axis constants as arrays: an array operand is cheaper for numpy than a Python scalar.
        self._resolution = np.full(n, encoder_resolution_rad)
        self._alpha_inv_dt = self._alpha * self._inv_dt
        self._one_minus_alpha = 1.0 - self._alpha
        # F = K e − K J (q̂ − q) − D J q̇ + F_ff: both J products come from one matrix product (``_jac_terms``,
        # columns J (q̂ − q) and J q̇), weighted by the columns [−K, −D] of ``_jac_weights``.
        self._jac_terms = np.zeros((n, 2))
        self._jac_weights = np.zeros((n, 2))
        # Right-hand sides of J, one column each: q̂ − q and the velocity estimate q̇ (kept here between steps).
        self._stack = np.zeros((n, 2))
        self.feedforward = np.zeros(n)
        self.target_pos = np.zeros((len(arms), 3))
        self.target_quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(arms), 1))
        self.q_meas = np.zeros(n)  # last encoder reading; the next step differentiates against it
        self._q_new = np.zeros(n)
        self._dq = np.zeros(n)
        self._qdot = self._stack[:, 1]
        # mj_jacSite writes (3, nv) blocks: rows 0-2 translation and 3-5 rotation of each arm's site.
        self._site_jac = np.zeros((len(arms), 6, model.nv))
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._bound: mujoco.MjData | None = None
        self._jac = np.zeros((n, n))
        self._err = np.zeros(n)
        self._delta = self._stack[:, 0]
        self._term_delta, self._term_vel = self._jac_terms[:, 0], self._jac_terms[:, 1]
        self._rot = np.zeros(3)
        self._quat = np.zeros(4)
        self._wrench = np.zeros(n)
        self._tau = np.zeros(n)
        # The D/A (:func:`sim.hydraulics.quantize_command`) folded into the torque scaling: the code is
        # rint(clip(τ / τ_max, −1, 1) · h + h) with h = (2**bits − 1) / 2, computed as
        # rint(clip(τ · (h / τ_max) + h, 0, 2 h)); the valve command is then code / h − 1.
        half = (2.0**DA_BITS - 1.0) / 2.0
        self._code_scale = self._inv_limit * half
        self._code_offset = np.full(n, half)
        self._code_top = np.full(n, 2.0 * half)
        self._code_zero = np.zeros(n)
        self._code_step = np.full(n, 1.0 / half)
        self._code_one = np.ones(n)
        self._code = np.zeros(n)

    def reset(self, data: mujoco.MjData) -> None:
        """Set D from each arm's apparent mass at ``data`` and restart the velocity estimate.

        Set :attr:`target_pos` (m, world, one row per arm), :attr:`target_quat` and :attr:`feedforward`
        (N, N·m, world, about the site; 6 per arm) before stepping.
        """
        m_inv = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_solveM(self.model, data, m_inv, np.eye(self.model.nv))
        for k, arm in enumerate(self.arms):
            mujoco.mj_jacSite(self.model, data, self._jacp, self._jacr, arm.site)
            dofs = self._dofs[k]
            jac = np.vstack([self._jacp[:, dofs], self._jacr[:, dofs]])
            lam_inv = jac @ m_inv[dofs, dofs] @ jac.T
            self.apparent_mass[6 * k : 6 * k + 6] = 1.0 / np.diag(lam_inv)
        ratio = np.concatenate([np.full(6, g.damping_ratio) for g in self.gains])
        self.damping[:] = 2.0 * ratio * np.sqrt(self.stiffness * self.apparent_mass)
        # K and D enter the step through these weights (see ``_jac_terms``).
        self._jac_weights[:, 0] = -self.stiffness
        self._jac_weights[:, 1] = -self.damping
        quantize_angles(data.qpos[self._q], self.resolution, self.q_meas)
        self._qdot[:] = 0.0

    _STATE = ("apparent_mass", "damping", "_jac_weights", "feedforward", "target_pos", "target_quat", "q_meas", "_qdot")

    def snapshot(self) -> dict[str, np.ndarray]:
        """Copies of everything :meth:`step` reads between calls (targets, estimates, gains in use)."""
        return {name: getattr(self, name).copy() for name in self._STATE}

    def restore(self, snapshot: dict[str, np.ndarray]) -> None:
        """Return to a :meth:`snapshot` (in place: the arrays keep their identity)."""
        for name in self._STATE:
            getattr(self, name)[...] = snapshot[name]

    def _bind(self, data: mujoco.MjData) -> None:
        """Views into ``data`` and the scratch buffers used every step (``data``'s arrays never move)."""
        self._bound = data
        self._qpos_view = data.qpos[self._q]
        self._ctrl_view = data.ctrl[self._ctrl]
        self._per_arm = []
        for k, arm in enumerate(self.arms):
            r = 6 * k
            site_jac = self._site_jac[k]
            # A site aligned with its body has the body's orientation quaternion, which MuJoCo already
            # computed; otherwise it is recovered from the site's rotation matrix every step.
            aligned = bool(np.all(self.model.site_quat[arm.site] == (1.0, 0.0, 0.0, 0.0)))
            body_quat = data.xquat[self.model.site_bodyid[arm.site]] if aligned else None
            self._per_arm.append(
                (
                    arm.site,
                    data.site_xpos[arm.site],
                    data.site_xmat[arm.site],
                    body_quat,
                    data.site_xmat[arm.site].reshape(3, 3),
                    self.target_pos[k],
                    self.target_quat[k],
                    site_jac[:3],
                    site_jac[3:],
                    self._jac[r : r + 6, r : r + 6],
                    site_jac[:, self._dofs[k]],
                    self._err[r : r + 3],
                    self._err[r + 3 : r + 6],
                )
            )

    def step(self, data: mujoco.MjData) -> None:
        """Read the encoders, compute the impedance torques and write the D/A-quantised valve commands."""
        # Positional ``out`` and ``ndarray.dot``: numpy's keyword parsing costs as much as these tiny operations.
        if data is not self._bound:
            self._bind(data)
        q_true, q_prev, q_meas, dq, qdot = self._qpos_view, self.q_meas, self._q_new, self._dq, self._qdot
        np.divide(q_true, self._resolution, q_meas)
        np.rint(q_meas, q_meas)
        np.multiply(q_meas, self._resolution, q_meas)
        # Encoder velocity: finite difference of the counts through a first-order low-pass,
        # q̇ ← (1 − α) q̇ + (α / dt) Δq̂.
        np.subtract(q_meas, q_prev, dq)
        np.multiply(dq, self._alpha_inv_dt, dq)
        np.multiply(qdot, self._one_minus_alpha, qdot)
        np.add(qdot, dq, qdot)
        # The reading becomes the previous one by swapping buffers rather than copying.
        self.q_meas, self._q_new = q_meas, q_prev
        model, quat, rot = self.model, self._quat, self._rot
        for (
            site,
            xpos,
            xmat,
            body_quat,
            frame,
            target_pos,
            target_quat,
            jp,
            jr,
            jac_block,
            jac_src,
            e_pos,
            e_rot,
        ) in self._per_arm:
            mujoco.mj_jacSite(model, data, jp, jr, site)
            jac_block[...] = jac_src
            np.subtract(target_pos, xpos, e_pos)
            if body_quat is None:
                mujoco.mju_mat2Quat(quat, xmat)
                body_quat = quat
            # Orientation error in the site frame, rotated into the world frame.
            mujoco.mju_subQuat(rot, target_quat, body_quat)
            frame.dot(rot, e_rot)
        jac, jac_terms, w, tau, code = self._jac, self._jac_terms, self._wrench, self._tau, self._code
        # What the encoders say differs from the true pose by J (q̂ − q); the controller only knows q̂.
        np.subtract(q_meas, q_true, self._delta)
        jac.dot(self._stack, jac_terms)
        np.multiply(jac_terms, self._jac_weights, jac_terms)
        np.multiply(self._err, self.stiffness, w)
        np.add(w, self._term_delta, w)
        np.add(w, self._term_vel, w)
        np.add(w, self.feedforward, w)
        w.dot(jac, tau)
        np.multiply(tau, self._code_scale, code)
        np.add(code, self._code_offset, code)
        np.minimum(code, self._code_top, out=code)
        np.maximum(code, self._code_zero, out=code)
        np.rint(code, code)
        np.multiply(code, self._code_step, code)
        np.subtract(code, self._code_one, self._ctrl_view)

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
from sim.hydraulics import quantize_command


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

    def __init__(self, model: mujoco.MjModel, arms: tuple[ArmBinding, ...], gains: tuple[ImpedanceGains, ...],
                 torque_limit: np.ndarray, encoder_resolution_rad: float) -> None:
        n = 6 * len(arms)
        q0, d0, a0 = arms[0].qpos, arms[0].dof, arms[0].act
        for k, arm in enumerate(arms):
            if (arm.qpos, arm.dof, arm.act) != (q0 + 6 * k, d0 + 6 * k, a0 + 6 * k):
                raise SimError("impedance control needs the arms' joints in one contiguous block "
                               "(qpos, dofs and actuators in arm order)")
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
        self._alpha = np.concatenate([np.full(6, 1.0 - math.exp(-2.0 * math.pi * g.velocity_cutoff_hz * dt))
                                      for g in gains])
        self._inv_dt = 1.0 / dt
        self.apparent_mass = np.ones(n)
        self.damping = np.zeros(n)
        self.feedforward = np.zeros(n)
        self.target_pos = np.zeros((len(arms), 3))
        self.target_quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(arms), 1))
        self.q_meas = np.zeros(n)
        self._q_prev = np.zeros(n)
        self._dq = np.zeros(n)
        self._qdot = np.zeros(n)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._bound: mujoco.MjData | None = None
        self._jac = np.zeros((n, n))
        self._err = np.zeros(n)
        self._rot = np.zeros(3)
        self._quat = np.zeros(4)
        self._vel = np.zeros(n)
        self._wrench = np.zeros(n)
        self._tau = np.zeros(n)
        self._u = np.zeros(n)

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
            self.apparent_mass[6 * k:6 * k + 6] = 1.0 / np.diag(lam_inv)
        ratio = np.concatenate([np.full(6, g.damping_ratio) for g in self.gains])
        self.damping[:] = 2.0 * ratio * np.sqrt(self.stiffness * self.apparent_mass)
        quantize_angles(data.qpos[self._q], self.resolution, self.q_meas)
        self._q_prev[:] = self.q_meas
        self._qdot[:] = 0.0

    _STATE = ("apparent_mass", "damping", "feedforward", "target_pos", "target_quat", "q_meas", "_q_prev", "_qdot")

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
            self._per_arm.append((arm.site, data.site_xpos[arm.site], data.site_xmat[arm.site],
                                  data.site_xmat[arm.site].reshape(3, 3), self.target_pos[k], self.target_quat[k],
                                  self._jac[r:r + 3, r:r + 6], self._jac[r + 3:r + 6, r:r + 6],
                                  self._jacp[:, self._dofs[k]], self._jacr[:, self._dofs[k]],
                                  self._err[r:r + 3], self._err[r + 3:r + 6]))

    def step(self, data: mujoco.MjData) -> None:
        """Read the encoders, compute the impedance torques and write the D/A-quantised valve commands."""
        if data is not self._bound:
            self._bind(data)
        q_true = self._qpos_view
        q_meas = quantize_angles(q_true, self.resolution, self.q_meas)
        # Encoder velocity: finite difference of the counts, low-passed.
        dq = self._dq
        np.subtract(q_meas, self._q_prev, out=dq)
        dq *= self._inv_dt
        dq -= self._qdot
        dq *= self._alpha
        self._qdot += dq
        self._q_prev[:] = q_meas
        model, jacp, jacr, quat, rot = self.model, self._jacp, self._jacr, self._quat, self._rot
        for site, xpos, xmat, frame, target_pos, target_quat, jp, jr, jp_src, jr_src, e_pos, e_rot in self._per_arm:
            mujoco.mj_jacSite(model, data, jacp, jacr, site)
            jp[...] = jp_src
            jr[...] = jr_src
            np.subtract(target_pos, xpos, out=e_pos)
            mujoco.mju_mat2Quat(quat, xmat)
            mujoco.mju_subQuat(rot, target_quat, quat)
            np.dot(frame, rot, out=e_rot)
        jac, err = self._jac, self._err
        # What the encoders say differs from the true pose by J (q̂ − q); the controller only knows q̂.
        np.subtract(q_meas, q_true, out=dq)
        err -= jac @ dq
        np.dot(jac, self._qdot, out=self._vel)
        w = self._wrench
        np.multiply(self.stiffness, err, out=w)
        self._vel *= self.damping
        w -= self._vel
        w += self.feedforward
        np.dot(jac.T, w, out=self._tau)
        np.multiply(self._tau, self._inv_limit, out=self._u)
        self._ctrl_view[:] = quantize_command(self._u, self._u)

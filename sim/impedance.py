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

The per-step work is one compiled kernel (:func:`impedance_step`), Jacobians included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit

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


# Rows of the per-joint constants handed to :func:`impedance_step`.
_ROW_RESOLUTION = 0  # encoder resolution, rad
_ROW_ALPHA_INV_DT = 1  # α / dt of the velocity low-pass, 1/s
_ROW_ONE_MINUS_ALPHA = 2  # 1 − α
_ROW_STIFFNESS = 3  # K
_ROW_MINUS_STIFFNESS = 4  # −K (weights the encoder correction J (q̂ − q))
_ROW_MINUS_DAMPING = 5  # −D
_ROW_CODE_SCALE = 6  # h / τ_max, 1/(N·m)
_ROW_CODE_OFFSET = 7  # h
_ROW_CODE_TOP = 8  # 2 h
_ROW_CODE_STEP = 9  # 1 / h
_N_ROWS = 10


@njit(cache=True, nogil=True)
def orientation_error(target_quat: np.ndarray, quat: np.ndarray, out: np.ndarray) -> None:
    """Rotation vector (rad, (3,), in the frame of ``quat``) from unit quaternion ``quat`` to ``target_quat``.

    Same arithmetic as ``mujoco.mju_subQuat(out, target_quat, quat)``: ``quat ⊗ exp(out / 2) = target_quat``,
    angle wrapped to (−π, π]. Quaternions are (w, x, y, z).
    """
    # q = conj(quat) ⊗ target_quat, term by term as mju_mulQuat writes it.
    a0, a1, a2, a3 = quat[0], -quat[1], -quat[2], -quat[3]
    b0, b1, b2, b3 = target_quat[0], target_quat[1], target_quat[2], target_quat[3]
    w = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    x = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
    y = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
    z = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
    sin_half = math.sqrt(x * x + y * y + z * z)
    if sin_half < 1e-15:  # mjMINVAL: no defined axis, MuJoCo takes x
        x, y, z = 1.0, 0.0, 0.0
    else:
        inv = 1.0 / sin_half
        x, y, z = x * inv, y * inv, z * inv
    angle = 2.0 * math.atan2(sin_half, w)
    if angle > math.pi:
        angle -= 2.0 * math.pi
    out[0], out[1], out[2] = x * angle, y * angle, z * angle


@njit(cache=True, nogil=True)
def site_jacobian(cdof: np.ndarray, root_com: np.ndarray, point: np.ndarray, dof: int, out: np.ndarray) -> None:
    """Jacobian (6, 6) of a world ``point`` (m) on an arm whose six dofs start at ``dof``: rows x, y, z
    translation (m/rad) then rotation, columns the arm's joints; the same arithmetic as ``mj_jacSite``.

    ``cdof`` (nv, 6) the data's com-based motion axes (rotation, translation), ``root_com`` (3,) the subtree
    centre of mass of the arm's root body. Only valid when those six dofs are the site's whole dof chain.
    """
    ox, oy, oz = point[0] - root_com[0], point[1] - root_com[1], point[2] - root_com[2]
    for j in range(6):
        ax, ay, az = cdof[dof + j, 0], cdof[dof + j, 1], cdof[dof + j, 2]
        out[0, j] = cdof[dof + j, 3] + (ay * oz - az * oy)
        out[1, j] = cdof[dof + j, 4] + (az * ox - ax * oz)
        out[2, j] = cdof[dof + j, 5] + (ax * oy - ay * ox)
        out[3, j], out[4, j], out[5, j] = ax, ay, az


@njit(cache=True, nogil=True)
def impedance_step(
    q_true: np.ndarray,
    ctrl: np.ndarray,
    q_meas: np.ndarray,
    qdot: np.ndarray,
    cdof: np.ndarray,
    subtree_com: np.ndarray,
    indices: np.ndarray,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    xquat: np.ndarray,
    target_pos: np.ndarray,
    target_quat: np.ndarray,
    coefficients: np.ndarray,
    feedforward: np.ndarray,
) -> None:
    """One 1 kHz period of the stacked impedance controllers (module docstring), in place.

    ``q_true`` (n,) true joint angles (rad) of the arms' block of qpos, n = 6 · arms; ``ctrl`` (n,) their
    valve commands (written, in [−1, 1], D/A-quantised); ``q_meas`` (n,) the previous encoder reading and
    ``qdot`` (n,) the velocity estimate (rad/s), both updated. ``cdof`` (nv, 6), ``subtree_com`` (nbody, 3),
    ``site_xpos``, ``site_xmat``, ``xquat``: the data's arrays after the forward pass (world frame).
    ``indices`` (arms, 4): site id, its body id, the arm's first dof and the arm's root body (its six dofs
    are all that move the site). ``target_pos`` (arms, 3) m, ``target_quat`` (arms, 4), ``feedforward``
    (n,) N, N·m (world, about the site); ``coefficients`` (10, n) the per-joint constants (``_ROW_*``).
    """
    n = q_true.shape[0]
    delta = np.empty(n)
    for i in range(n):
        resolution = coefficients[_ROW_RESOLUTION, i]
        reading = np.rint(q_true[i] / resolution) * resolution
        # Encoder velocity: finite difference of the counts through a first-order low-pass,
        # q̇ ← (1 − α) q̇ + (α / dt) Δq̂.
        change = (reading - q_meas[i]) * coefficients[_ROW_ALPHA_INV_DT, i]
        qdot[i] = qdot[i] * coefficients[_ROW_ONE_MINUS_ALPHA, i] + change
        q_meas[i] = reading
        # What the encoders say differs from the true pose by J (q̂ − q); the controller only knows q̂.
        delta[i] = reading - q_true[i]
    error = np.empty(6)
    rot = np.empty(3)
    wrench = np.empty(6)
    jac = np.empty((6, 6))
    for k in range(indices.shape[0]):
        site, body, dof, root = indices[k, 0], indices[k, 1], indices[k, 2], indices[k, 3]
        site_jacobian(cdof, subtree_com[root], site_xpos[site], dof, jac)
        for i in range(3):
            error[i] = target_pos[k, i] - site_xpos[site, i]
        # Orientation error in the site frame (aligned with its body), rotated into the world frame.
        orientation_error(target_quat[k], xquat[body], rot)
        for i in range(3):
            frame_row = 3 * i
            error[3 + i] = (
                site_xmat[site, frame_row] * rot[0]
                + site_xmat[site, frame_row + 1] * rot[1]
                + site_xmat[site, frame_row + 2] * rot[2]
            )
        # F = K e − K J (q̂ − q) − D J q̇ + F_ff
        r = 6 * k
        for i in range(6):
            jac_delta = 0.0
            jac_vel = 0.0
            for j in range(6):
                jac_delta += jac[i, j] * delta[r + j]
                jac_vel += jac[i, j] * qdot[r + j]
            wrench[i] = (
                error[i] * coefficients[_ROW_STIFFNESS, r + i]
                + jac_delta * coefficients[_ROW_MINUS_STIFFNESS, r + i]
                + jac_vel * coefficients[_ROW_MINUS_DAMPING, r + i]
                + feedforward[r + i]
            )
        # τ = Jᵀ F, then the D/A code rint(clip(τ h / τ_max + h, 0, 2 h)) and the command code / h − 1.
        for j in range(6):
            tau = 0.0
            for i in range(6):
                tau += wrench[i] * jac[i, j]
            code = tau * coefficients[_ROW_CODE_SCALE, r + j] + coefficients[_ROW_CODE_OFFSET, r + j]
            top = coefficients[_ROW_CODE_TOP, r + j]
            if code > top:  # noqa: PLR1730 (NaN must pass through, as with np.minimum; min() may not)
                code = top
            if code < 0.0:  # noqa: PLR1730
                code = 0.0
            ctrl[r + j] = np.rint(code) * coefficients[_ROW_CODE_STEP, r + j] - 1.0


@dataclass(frozen=True)
class ArmBinding:
    """Where one arm lives in the model: control site id, first qpos / dof / actuator address of its 6 joints."""

    site: int
    qpos: int
    dof: int
    act: int


def _arm_root(model: mujoco.MjModel, arm: ArmBinding) -> int:
    """Root body of ``arm`` after checking that its six dofs are all that move its control site.

    Raises :class:`SimError` otherwise (the compiled Jacobian covers those six columns only).
    """
    body = int(model.body_weldid[model.site_bodyid[arm.site]])
    chain = []
    dof = int(model.body_dofadr[body] + model.body_dofnum[body] - 1) if model.body_dofnum[body] else -1
    while dof >= 0:
        chain.append(dof)
        dof = int(model.dof_parentid[dof])
    if sorted(chain) != list(range(arm.dof, arm.dof + 6)):
        raise SimError(f"control site {arm.site} must be moved by exactly the arm's dofs {arm.dof}..{arm.dof + 5}")
    return int(model.body_rootid[model.site_bodyid[arm.site]])


class ImpedanceController:
    """Cartesian impedance controllers of several arms, evaluated together (see module docstring).

    Each arm has its own gains, targets and feed-forward; the arms are stacked into one vector of
    ``6 · n_arms`` joints and stepped by one kernel call. The arms' joints must occupy one contiguous block
    of qpos, dofs and actuators, in the order given (the cell builds them so); each control site must be
    aligned with its body and moved by its arm's six dofs only (fixed base). :class:`SimError` otherwise.
    ``torque_limit`` ((6·n_arms,), N·m) scales torques to valve commands.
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
        for arm in arms:
            # The kernel reads the site orientation from its body's quaternion, which MuJoCo computes anyway.
            if not np.all(model.site_quat[arm.site] == (1.0, 0.0, 0.0, 0.0)):
                raise SimError(f"control site {arm.site} must be aligned with its body (site quat 1 0 0 0)")
        inv_limit = 1.0 / np.asarray(torque_limit, dtype=float)
        dt = model.opt.timestep
        alpha = np.concatenate([np.full(6, 1.0 - math.exp(-2.0 * math.pi * g.velocity_cutoff_hz * dt)) for g in gains])
        self.apparent_mass = np.ones(n)
        self.damping = np.zeros(n)
        self.feedforward = np.zeros(n)
        self.target_pos = np.zeros((len(arms), 3))
        self.target_quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(arms), 1))
        self.q_meas = np.zeros(n)  # last encoder reading; the next step differentiates against it
        self._qdot = np.zeros(n)  # low-passed encoder velocity, rad/s
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._indices = np.array(
            [(arm.site, model.site_bodyid[arm.site], arm.dof, _arm_root(model, arm)) for arm in arms], dtype=np.int64
        ).reshape(len(arms), 4)
        # Per-joint constants of the kernel, one row each (see the ``_ROW_*`` indices). The D/A
        # (:func:`sim.hydraulics.quantize_command`) is folded into the torque scaling: the code is
        # rint(clip(τ / τ_max, −1, 1) · h + h) with h = (2**bits − 1) / 2, computed as
        # rint(clip(τ · (h / τ_max) + h, 0, 2 h)); the valve command is then code / h − 1.
        half = (2.0**DA_BITS - 1.0) / 2.0
        self._coefficients = np.zeros((_N_ROWS, n))
        self._coefficients[_ROW_RESOLUTION] = encoder_resolution_rad
        self._coefficients[_ROW_ALPHA_INV_DT] = alpha * (1.0 / dt)
        self._coefficients[_ROW_ONE_MINUS_ALPHA] = 1.0 - alpha
        self._coefficients[_ROW_STIFFNESS] = self.stiffness
        self._coefficients[_ROW_CODE_SCALE] = inv_limit * half
        self._coefficients[_ROW_CODE_OFFSET] = half
        self._coefficients[_ROW_CODE_TOP] = 2.0 * half
        self._coefficients[_ROW_CODE_STEP] = 1.0 / half
        self._bound: mujoco.MjData | None = None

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
        self._coefficients[_ROW_MINUS_STIFFNESS] = -self.stiffness
        self._coefficients[_ROW_MINUS_DAMPING] = -self.damping
        quantize_angles(data.qpos[self._q], self.resolution, self.q_meas)
        self._qdot[:] = 0.0

    _STATE = (
        "apparent_mass",
        "damping",
        "_coefficients",
        "feedforward",
        "target_pos",
        "target_quat",
        "q_meas",
        "_qdot",
    )

    def snapshot(self) -> dict[str, np.ndarray]:
        """Copies of everything :meth:`step` reads between calls (targets, estimates, gains in use)."""
        return {name: getattr(self, name).copy() for name in self._STATE}

    def restore(self, snapshot: dict[str, np.ndarray]) -> None:
        """Return to a :meth:`snapshot` (in place: the arrays keep their identity)."""
        for name in self._STATE:
            getattr(self, name)[...] = snapshot[name]

    def _bind(self, data: mujoco.MjData) -> None:
        """Views into ``data`` used every step (``data``'s arrays never move)."""
        self._bound = data
        # Every argument of the kernel is an array that is only ever written in place, so the tuple is bound
        # once: gathering fourteen attributes per call would cost a third of the kernel's own time.
        self._kernel_args = (
            data.qpos[self._q],
            data.ctrl[self._ctrl],
            self.q_meas,
            self._qdot,
            data.cdof,
            data.subtree_com,
            self._indices,
            data.site_xpos,
            data.site_xmat,
            data.xquat,
            self.target_pos,
            self.target_quat,
            self._coefficients,
            self.feedforward,
        )

    def step(self, data: mujoco.MjData) -> None:
        """Read the encoders, compute the impedance torques and write the D/A-quantised valve commands."""
        if data is not self._bound:
            self._bind(data)
        impedance_step(*self._kernel_args)

"""Probe samples of a take and their label audit: flag a sample whose commanded motion contradicts its class.

:func:`window_take` cuts one take (no re-seat inside), after its first ``settle_s``, into the feature
windows of :mod:`sim.contact_state` and the same windows of the commanded motion; :func:`audit_labels`
flags samples.

A sample is flagged when the window mean of the commanded line offset or sleeve roll does not do what
the case asks:

- a pushed axis whose mean push is below ``audit_fraction · push_amplitude_mm`` (or of the wrong sign),
- a held axis whose |mean| reaches that threshold,
- a sleeve roll of the wrong sign or below half of ``sleeve_roll_deg``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.contact_state import FEATURE_COLUMNS, check_label, motion_of, window_bounds, window_means
from sim.errors import InvalidParameterError
from sim.protocol import ProbeProtocol


@dataclass(frozen=True)
class TakeWindows:
    """The complete feature windows of one take.

    Attributes:
        bounds: (m, 2) ``[start, stop)`` step indices of the windows within the take (the first starts at
            ``protocol.settle_steps``).
        X: (m, 5) window-mean features Fx, Fy, Fz [N], Mx, Mz [N·m].
        motion_mm: (m, 2) window mean of the commanded line offset x, z, mm.
        roll_deg: (m,) window mean of the commanded sleeve roll, degrees.
    """

    bounds: np.ndarray
    X: np.ndarray
    motion_mm: np.ndarray
    roll_deg: np.ndarray


def window_take(
    protocol: ProbeProtocol,
    wrench: np.ndarray,
    line_offset_m: np.ndarray,
    sleeve_roll_rad: np.ndarray,
    *,
    max_windows: int | None = None,
) -> TakeWindows:
    """The first ``max_windows`` (default: all) complete windows of one take's 1 kHz rows after its settling.

    The windows tile the rows from ``protocol.settle_steps`` on; a take shorter than that has none.

    Args:
        wrench: (n, 6) sensed wrench, N and N·m; must be finite.
        line_offset_m: (n, 3) commanded line offset, m.
        sleeve_roll_rad: (n,) commanded sleeve roll, rad.

    Raises:
        InvalidParameterError: ``wrench`` is not (n, 6) or not finite, or the rows differ in length.
    """
    w = np.asarray(wrench, dtype=float)
    offset = np.asarray(line_offset_m, dtype=float)
    roll = np.asarray(sleeve_roll_rad, dtype=float)
    if w.ndim != 2 or w.shape[1] != 6 or not np.all(np.isfinite(w)):
        raise InvalidParameterError("wrench", f"shape {w.shape} or non-finite values", allowed="finite (n, 6)")
    if offset.shape != (len(w), 3) or roll.shape != (len(w),):
        raise InvalidParameterError(
            "line_offset_m",
            f"{offset.shape} and sleeve_roll_rad {roll.shape} for {len(w)} wrench rows",
            allowed=f"({len(w)}, 3) and ({len(w)},)",
        )
    start = min(protocol.settle_steps, len(w))
    bounds = window_bounds(
        len(w) - start, stream_rate_hz=protocol.stream_rate_hz, sample_rate_hz=protocol.sample_rate_hz
    )[:max_windows]
    return TakeWindows(
        bounds=bounds + start,
        X=window_means(w[start:, FEATURE_COLUMNS], bounds),
        motion_mm=window_means(offset[start:, [0, 2]] * 1000.0, bounds),
        roll_deg=np.degrees(window_means(roll[start:], bounds)),
    )


@dataclass(frozen=True)
class AuditResult:
    """Label audit of one class's samples: ``flagged[i]`` and a human-readable ``reasons[i]`` ("" when fine)."""

    label: int
    flagged: np.ndarray
    reasons: tuple[str, ...]

    @property
    def n_flagged(self) -> int:
        return int(np.count_nonzero(self.flagged))


def audit_labels(protocol: ProbeProtocol, label: int, motion_mm: np.ndarray, roll_deg: np.ndarray) -> AuditResult:
    """Flag the samples of class ``label`` whose commanded motion contradicts it.

    Args:
        protocol: gives ``audit_fraction``, ``push_amplitude_mm`` and ``sleeve_roll_deg``.
        label: the class 1..18 the samples are labelled with.
        motion_mm: (m, 2) window means of the commanded line offset (x, z), mm, one row per sample.
        roll_deg: (m,) window means of the commanded sleeve roll, degrees.

    Raises:
        InvalidParameterError: ``label`` is not a class, or ``roll_deg`` has not one row per sample.
    """
    label = check_label(label)
    motion = np.asarray(motion_mm, dtype=float).reshape(-1, 2)
    roll = np.asarray(roll_deg, dtype=float).reshape(-1)
    if roll.shape[0] != motion.shape[0]:
        raise InvalidParameterError(
            "roll_deg", f"has {roll.shape[0]} rows for {motion.shape[0]} samples", allowed="one row per sample"
        )
    dx, dz, dphi = motion_of(label)
    threshold = protocol.audit_fraction * protocol.push_amplitude_mm
    reasons: list[str] = [""] * motion.shape[0]
    flags = np.zeros(motion.shape[0], dtype=bool)
    for axis, (name, sign) in enumerate((("x", dx), ("z", dz))):
        value = motion[:, axis]
        bad = (np.abs(value) >= threshold) if sign == 0 else (sign * value < threshold)
        want = (
            f"hold {name} (|mean| < {threshold:.2f} mm)"
            if sign == 0
            else f"push {'+' if sign > 0 else '−'}{name} (>= {threshold:.2f} mm)"
        )
        for i in np.flatnonzero(bad):
            reasons[i] += f"{name}: commanded {value[i]:+.2f} mm, case wants {want}; "
        flags |= bad
    bad_roll = dphi * roll < 0.5 * protocol.sleeve_roll_deg
    for i in np.flatnonzero(bad_roll):
        reasons[i] += f"roll: {roll[i]:+.2f}°, case wants {'+' if dphi > 0 else '−'}{protocol.sleeve_roll_deg:g}°; "
    flags |= bad_roll
    return AuditResult(label=label, flagged=flags, reasons=tuple(r.rstrip("; ") for r in reasons))

"""Force scale between two line types: how much larger the target's contact wrenches are than the source's.

Physics (first order). During a probe the gripper moves the line centre laterally by δ while the tip is
engaged in the sleeve bore. The tip moves freely through the radial clearance c/2, after which the line
bends as a beam of flexural rigidity EI over the free span ℓ between gripper and sleeve (a rig
dimension, the same for every line): the lateral contact force is F = κ·EI·(δ − c/2)/ℓ³ with a boundary
constant κ (3 cantilever … 12 guided) that does not depend on the line. The moments at the F/T sensor
are these forces times rig levers, and the axial force is friction times the normal force, so all five
features scale with the same factor:

    s = F_target / F_source = (EI_t / EI_s) · (δ − c_t/2) / (δ − c_s/2)

with δ = ``offset_mm`` (a typical probe push, default 3 mm) and each deflection floored at 10 % of δ
so a clearance as large as the push cannot zero or flip the scale. For the paper's lines (clearance 1 mm
each) the clearance factor cancels: Type A → Type B is s = 2.5 / 12 = 0.208.

What is left out, and why: the diameter acts through EI only (the catalogue gives EI directly); the
line's weight does not reach the tared sensor; friction changes Fy *relative to* the lateral forces —
the ratios themselves, which the paper's assumption holds fixed — so it cannot be a common scale; the
compliance of the impedance-controlled arm acts in series with the line (k_eff = 1/(1/k_line + 1/k_arm)),
which pulls the true factor from s towards 1 for stiff lines. :func:`calibrate_scale` measures the factor
from a short calibration recording of the target and absorbs all of these.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from learning.classes import CLASSES, validate_labels
from learning.errors import InvalidInputError
from learning.fuzzy.ratios import as_features, characteristic_length, contact_mask, wrench_norm
from learning.fuzzy.rules import CONTACT_FRACTION, MIN_SAMPLES_PER_CLASS, FuzzyRuleBase

#: Typical lateral push of the line centre during a probe, mm.
PROBE_OFFSET_MM = 3.0
#: Smallest effective deflection, as a fraction of the push.
_MIN_DEFLECTION_FRACTION = 0.1
#: Quantiles of the wrench norm compared by the unlabelled calibration.
CALIBRATION_QUANTILES = (0.5, 0.75, 0.9)


def _positive(line: Mapping[str, Any], role: str, key: str) -> float:
    if not isinstance(line, Mapping):
        raise InvalidInputError(
            role, f"must be a line-type mapping, got {type(line).__name__}", allowed="LineType.to_dict()"
        )
    if key not in line:
        raise InvalidInputError(f"{role}.{key}", "is missing", allowed="LineType.to_dict() keys")
    value = line[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise InvalidInputError(f"{role}.{key}", f"{value!r} is not a positive number", allowed="> 0, finite")
    return float(value)


def force_scale(source: Mapping[str, Any], target: Mapping[str, Any], *, offset_mm: float = PROBE_OFFSET_MM) -> float:
    """Scale factor target/source of the contact wrench magnitudes (module docstring has the derivation).

    ``source`` and ``target`` are line-type mappings (``LineType.to_dict()``); only
    ``bending_stiffness_Nm2`` and ``clearance_mm`` enter.
    """
    if (
        isinstance(offset_mm, bool)
        or not isinstance(offset_mm, (int, float))
        or not math.isfinite(offset_mm)
        or offset_mm <= 0
    ):
        raise InvalidInputError("offset_mm", f"{offset_mm!r} is not a positive push", allowed="> 0 mm")
    ei_s = _positive(source, "source", "bending_stiffness_Nm2")
    ei_t = _positive(target, "target", "bending_stiffness_Nm2")
    floor = _MIN_DEFLECTION_FRACTION * offset_mm
    deflection_s = max(offset_mm - _positive(source, "source", "clearance_mm") / 2, floor)
    deflection_t = max(offset_mm - _positive(target, "target", "clearance_mm") / 2, floor)
    return (ei_t / ei_s) * (deflection_t / deflection_s)


def calibrate_scale(
    source_X: npt.ArrayLike,
    calibration_X: npt.ArrayLike,
    *,
    source_y: npt.ArrayLike | None = None,
    calibration_y: npt.ArrayLike | None = None,
    length_m: float | None = None,
) -> float:
    """Measured force scale target/source from one short calibration recording of the target line.

    Magnitudes are the length-weighted wrench norms W = |(F, M/L)| (L fitted from ``source_X`` unless
    given), without the low-load samples (below 20 % of the median, per class when classes are
    compared). With ``source_y``, samples are
    compared class by class: the calibration samples take ``calibration_y`` or, if omitted, the class
    the source's fuzzy rule base infers from their (scale-free) ratios; the scale is the count-weighted
    median over classes of median W_calibration / median W_source. This is right even when the
    recording covers only one or two cases. Without labels (or when no class has >= 3 samples in both),
    it is the median over the quantiles 50/75/90 % of Q_calibration / Q_source, which assumes the
    recording visits the contact states in similar proportions as the source probe.
    """
    src = as_features(source_X, field="source_X")
    cal = as_features(calibration_X, field="calibration_X")
    length = characteristic_length(src) if length_m is None else length_m
    w_src = wrench_norm(src, length_m=length)
    w_cal = wrench_norm(cal, length_m=length)
    keep_src = contact_mask(w_src, fraction=CONTACT_FRACTION)
    keep_cal = contact_mask(w_cal, fraction=CONTACT_FRACTION)
    if keep_src.sum() < MIN_SAMPLES_PER_CLASS:
        raise InvalidInputError(
            "source_X",
            "has too few samples with a nonzero wrench",
            allowed=f">= {MIN_SAMPLES_PER_CLASS} loaded samples",
        )
    if keep_cal.sum() < MIN_SAMPLES_PER_CLASS:
        raise InvalidInputError(
            "calibration_X",
            "has too few samples with a nonzero wrench",
            allowed=f">= {MIN_SAMPLES_PER_CLASS} loaded samples",
        )
    if source_y is not None:
        y_src = validate_labels(source_y, field="source_y")
        if y_src.shape[0] != src.shape[0]:
            raise InvalidInputError(
                "source_y",
                f"has {y_src.shape[0]} labels for {src.shape[0]} samples",
                allowed="one label per row of source_X",
            )
        if calibration_y is None:
            y_cal = FuzzyRuleBase.from_measurements(src, y_src, length_m=length).infer(cal).classes
        else:
            y_cal = validate_labels(calibration_y, field="calibration_y")
            if y_cal.shape[0] != cal.shape[0]:
                raise InvalidInputError(
                    "calibration_y",
                    f"has {y_cal.shape[0]} labels for {cal.shape[0]} samples",
                    allowed="one label per row of calibration_X",
                )
        ratios, weights = [], []
        for k in CLASSES:
            a, b = w_src[y_src == k], w_cal[y_cal == k]
            a, b = a[contact_mask(a, fraction=CONTACT_FRACTION)], b[contact_mask(b, fraction=CONTACT_FRACTION)]
            if a.size >= MIN_SAMPLES_PER_CLASS and b.size >= MIN_SAMPLES_PER_CLASS:
                ratios.append(np.median(b) / np.median(a))
                weights.append(b.size)
        if ratios:
            return _weighted_median(np.array(ratios), np.array(weights, dtype=np.float64))
    elif calibration_y is not None:
        raise InvalidInputError("calibration_y", "needs source_y to compare classes", allowed="give both or neither")
    q = np.array(CALIBRATION_QUANTILES)
    return float(np.median(np.quantile(w_cal[keep_cal], q) / np.quantile(w_src[keep_src], q)))


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    """Smallest value whose cumulative weight reaches half the total."""
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cumulative, 0.5 * cumulative[-1])])

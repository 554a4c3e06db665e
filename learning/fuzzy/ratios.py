"""Scale-invariant inputs of the fuzzy generator: the direction of the length-weighted wrench.

The five features (Fx, Fy, Fz [N], Mx, Mz [N·m], :data:`learning.features.FEATURE_NAMES` order) become a
dimensionless *wrench* ``w = (Fx, Fy, Fz, Mx/L, Mz/L)`` by dividing the moments by a characteristic
length ``L`` [m]. The ratios are the unit vector ``r = w / |w|``: every component is a signed ratio in
[−1, 1], e.g. ``Fx/|w|`` is the share of the lateral force in the whole load. ``L`` is fitted from the
measured data (median moment norm over median force norm) so that forces and moments weigh alike; any
fixed positive ``L`` keeps the ratios scale invariant.

Exact invariance: scaling ``X → k·X`` (k > 0) leaves ``r`` unchanged in exact arithmetic, but the
floating-point division differs from the unscaled one in the last bit or two. A last-bit difference
could flip a crisp fuzzy output lying on a rounding threshold, so the ratios are rounded to a binary grid
of 2⁻²⁰ ≈ 9.5·10⁻⁷ (250 times finer than the 12-bit sensor resolution). Then ``wrench_ratios(k·X)`` is
bit-identical to ``wrench_ratios(X)`` unless a component lies within a few ulps of a grid half-step
(probability ≈ 10⁻⁹ per component), and as long as ``k·X`` neither overflows nor underflows.

The zero wrench has no direction: its ratios are the zero vector (no NaN).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from learning.errors import InvalidInputError

#: Names of the ratio columns; ``W = |(Fx, Fy, Fz, Mx/L, Mz/L)|``.
RATIO_NAMES: tuple[str, ...] = ("Fx/W", "Fy/W", "Fz/W", "Mx/(L·W)", "Mz/(L·W)")
#: Number of wrench features the ratios are computed from.
N_FEATURES = 5
#: Characteristic length used when none is given or the data cannot define one, m.
DEFAULT_LENGTH_M = 0.1
#: Bounds of a fitted characteristic length, m: beyond these one group would drown the other.
LENGTH_BOUNDS_M = (1e-3, 10.0)
#: Ratios are rounded to multiples of this (a power of two, so the rounding itself is exact).
RATIO_GRID = 2.0**-20


def as_features(X: npt.ArrayLike, *, field: str = "X") -> npt.NDArray[np.float64]:
    """``X`` as a finite float64 array of shape (n, 5), or raise naming ``field``."""
    arr = np.asarray(X, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == N_FEATURES:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != N_FEATURES:
        raise InvalidInputError(
            field, f"shape {arr.shape} is not a feature matrix", allowed="(n, 5) columns Fx_N, Fy_N, Fz_N, Mx_Nm, Mz_Nm"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(field, "contains NaN or infinite values", allowed="finite numbers")
    return arr


def _check_length(length_m: float) -> float:
    if isinstance(length_m, bool) or not np.isfinite(length_m) or not length_m > 0:
        raise InvalidInputError("length_m", f"{length_m!r} is not a positive length", allowed="> 0 m, finite")
    return float(length_m)


def weighted_wrench(X: npt.ArrayLike, *, length_m: float = DEFAULT_LENGTH_M) -> npt.NDArray[np.float64]:
    """``(Fx, Fy, Fz, Mx/L, Mz/L)`` of each row, N; shape (n, 5)."""
    arr = as_features(X).copy()
    arr[:, 3:] /= _check_length(length_m)
    return arr


def wrench_norm(X: npt.ArrayLike, *, length_m: float = DEFAULT_LENGTH_M) -> npt.NDArray[np.float64]:
    """Magnitude ``W = |(Fx, Fy, Fz, Mx/L, Mz/L)|`` of each row, N; shape (n,). Homogeneous: W(kX) = k·W(X)."""
    w = weighted_wrench(X, length_m=length_m)
    peak = np.max(np.abs(w), axis=1)
    safe = np.where(peak > 0, peak, 1.0)
    # Dividing by the peak first keeps the squares away from overflow and underflow.
    norm: npt.NDArray[np.float64] = peak * np.sqrt(np.sum((w / safe[:, None]) ** 2, axis=1))
    return norm


def wrench_ratios(X: npt.ArrayLike, *, length_m: float = DEFAULT_LENGTH_M) -> npt.NDArray[np.float64]:
    """Scale-invariant ratios (see :data:`RATIO_NAMES`) of feature rows ``X`` (n, 5) → (n, 5), in [−1, 1].

    ``length_m`` is the characteristic length L [m] dividing the moments; a fuzzy rule base passes the
    one it was fitted with. Zero rows give zero ratios.
    """
    w = weighted_wrench(X, length_m=length_m)
    peak = np.max(np.abs(w), axis=1, keepdims=True)
    unit = w / np.where(peak > 0, peak, 1.0)
    norm = np.sqrt(np.sum(unit**2, axis=1, keepdims=True))
    ratios = unit / np.where(norm > 0, norm, 1.0)
    return np.round(ratios / RATIO_GRID) * RATIO_GRID


def characteristic_length(X: npt.ArrayLike) -> float:
    """Length L [m] making forces and moments weigh alike: median |(Mx, Mz)| / median |(Fx, Fy, Fz)|.

    Rows with a zero force or moment part are ignored; if nothing is left, :data:`DEFAULT_LENGTH_M`.
    The result is clipped to :data:`LENGTH_BOUNDS_M`.
    """
    arr = as_features(X)
    force = np.linalg.norm(arr[:, :3], axis=1)
    moment = np.linalg.norm(arr[:, 3:], axis=1)
    force, moment = force[force > 0], moment[moment > 0]
    if force.size == 0 or moment.size == 0:
        return DEFAULT_LENGTH_M
    return float(np.clip(np.median(moment) / np.median(force), *LENGTH_BOUNDS_M))


def contact_mask(norms: npt.NDArray[np.float64], *, fraction: float) -> npt.NDArray[np.bool_]:
    """Rows whose wrench norm is at least ``fraction`` of the median nonzero norm (the contact samples).

    Samples far below the typical load (approach, release) have directions dominated by sensor noise.
    """
    nonzero = norms[norms > 0]
    if nonzero.size == 0:
        return np.zeros(norms.shape, dtype=bool)
    return norms >= fraction * np.median(nonzero)

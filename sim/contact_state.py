"""The contact-state kernel: the 18-class codec, the 5 features, the feature windows (numpy only).

Shared by the simulation (probe protocol, recorder, discrete-event controller) and by :mod:`learning`
(datasets, LVQ, fuzzy virtual data), so that a class label, a feature column and a window mean mean the
same thing everywhere. A *class* (``label``, 1..18) is a contact state; a probe *case* is the protocol
instruction that records one class.

Class codec (paper Fig. 7): the line-centre motion in x and z (minus, zero or plus) and the sleeve roll
sign (plus or minus)::

    label = 1 + 6·i_x + 2·i_z + i_φ,   i_x, i_z ∈ {0: −, 1: 0, 2: +},   i_φ ∈ {0: +, 1: −}

=====  ====  ====  ====     =====  ====  ====  ====     =====  ====  ====  ====
class   Dx    Dz    Dφ      class   Dx    Dz    Dφ      class   Dx    Dz    Dφ
=====  ====  ====  ====     =====  ====  ====  ====     =====  ====  ====  ====
  1     −     −     +         7     0     −     +        13     +     −     +
  2     −     −     −         8     0     −     −        14     +     −     −
  3     −     0     +         9     0     0     +        15     +     0     +
  4     −     0     −        10     0     0     −        16     +     0     −
  5     −     +     +        11     0     +     +        17     +     +     +
  6     −     +     −        12     0     +     −        18     +     +     −
=====  ====  ====  ====     =====  ====  ====  ====     =====  ====  ====  ====

Features: (Fx, Fy, Fz [N], Mx, Mz [N·m]) of the 6-axis wrench in the paper frame (y insertion axis); My is
dropped because the line rotates freely about its own axis.

Windows: the 1 kHz stream is tiled by boundaries ``floor(k · stream_rate_hz / sample_rate_hz)``
(k = 0, 1, ...); a feature sample is the mean of its window and a trailing partial window is dropped. At
1000 Hz / 15 Hz the windows are 66 or 67 steps and 20 s give exactly 300 samples.

Every error is a :class:`sim.errors.InvalidParameterError` naming the field and the allowed range.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sim.errors import InvalidParameterError

N_CLASSES = 18
CLASSES: tuple[int, ...] = tuple(range(1, N_CLASSES + 1))
_SIGNS_XZ = (-1, 0, 1)
_SIGNS_PHI = (1, -1)

#: Feature column names, in the order of every feature vector ``X``.
FEATURE_NAMES: tuple[str, ...] = ("Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "Mz_Nm")
#: Wrench columns (Fx, Fy, Fz, Mx, My, Mz) that become the features; My (4) is left out.
FEATURE_COLUMNS: tuple[int, ...] = (0, 1, 2, 3, 5)
N_FEATURES = len(FEATURE_NAMES)
_COLUMN_INDEX = np.array(FEATURE_COLUMNS, dtype=np.intp)

# Boundaries are products of float rates; the tolerance keeps k·1000/15 at k = 300 from landing a hair
# below 20000 for rates whose ratio is not exactly representable.
_BOUNDARY_EPS = 1e-9


# ---- class codec ---------------------------------------------------------------------------------------
class Motion(NamedTuple):
    """Signs of a contact state: line-centre motion in x and z (−1, 0, +1), and sleeve roll sign (+1, −1)."""

    dx: int
    dz: int
    dphi: int

    def describe(self) -> str:
        """Operator instruction, e.g. ``"push +x, hold z, sleeve roll −"``."""
        word = {-1: "push −{}", 0: "hold {}", 1: "push +{}"}
        roll = "+" if self.dphi > 0 else "−"
        return f"{word[self.dx].format('x')}, {word[self.dz].format('z')}, sleeve roll {roll}"


def class_of(dx: int, dz: int, dphi: int) -> int:
    """Class label 1..18 of the motion signs (module table); raises naming ``dx``, ``dz`` or ``dphi``."""
    if dx not in _SIGNS_XZ:
        raise InvalidParameterError("dx", f"{dx!r} is not a sign", allowed="-1, 0, 1")
    if dz not in _SIGNS_XZ:
        raise InvalidParameterError("dz", f"{dz!r} is not a sign", allowed="-1, 0, 1")
    if dphi not in _SIGNS_PHI:
        raise InvalidParameterError("dphi", f"{dphi!r} is not a roll sign", allowed="-1, 1")
    return 1 + 6 * _SIGNS_XZ.index(dx) + 2 * _SIGNS_XZ.index(dz) + _SIGNS_PHI.index(dphi)


def check_label(label: object, *, field: str = "label") -> int:
    """``label`` as an int if it is a class 1..18 (numpy integers accepted, bools not), else raise naming ``field``."""
    if isinstance(label, bool) or not isinstance(label, (int, np.integer)) or not 1 <= label <= N_CLASSES:
        raise InvalidParameterError(field, f"{label!r} is not a contact class", allowed="integers 1..18")
    return int(label)


def motion_of(label: int) -> Motion:
    """Motion signs (Dx, Dz, Dφ) of class ``label`` (1..18)."""
    index = check_label(label) - 1
    return Motion(_SIGNS_XZ[index // 6], _SIGNS_XZ[(index // 2) % 3], _SIGNS_PHI[index % 2])


def instruction(label: int) -> str:
    """Operator instruction of class ``label``, e.g. ``"push +x, hold z, sleeve roll −"``."""
    return motion_of(label).describe()


#: ``MOTIONS[k - 1]`` is the (dx, dz, dphi) array of class k; shape (18, 3), int8.
MOTIONS = np.array([motion_of(k) for k in CLASSES], dtype=np.int8)


# ---- features and windows ------------------------------------------------------------------------------
def select_features(wrench: np.ndarray) -> np.ndarray:
    """(..., 6) wrench (Fx, Fy, Fz [N], Mx, My, Mz [N·m]) -> (..., 5) features in :data:`FEATURE_NAMES` order."""
    arr = np.asarray(wrench, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != 6:
        raise InvalidParameterError(
            "wrench", f"last axis must hold 6 components, got shape {arr.shape}", allowed="(..., 6)"
        )
    return arr[..., FEATURE_COLUMNS]


def _check_rates(stream_rate_hz: float, sample_rate_hz: float) -> float:
    """Stream/sample ratio (steps per window) after checking both rates."""
    for field, value in (("stream_rate_hz", stream_rate_hz), ("sample_rate_hz", sample_rate_hz)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InvalidParameterError(field, f"{value!r} is not a number", allowed="finite rate > 0 Hz")
        if not math.isfinite(value) or value <= 0:
            raise InvalidParameterError(field, f"{value!r} Hz is not a positive rate", allowed="finite rate > 0 Hz")
    if sample_rate_hz > stream_rate_hz:
        raise InvalidParameterError(
            "sample_rate_hz",
            f"{sample_rate_hz} Hz exceeds the stream rate {stream_rate_hz} Hz",
            allowed=f"0 < sample_rate_hz <= {stream_rate_hz}",
        )
    return float(stream_rate_hz) / float(sample_rate_hz)


def _boundary(k: int, ratio: float) -> int:
    return int(math.floor(k * ratio + _BOUNDARY_EPS))


def window_bounds(n_steps: int, *, stream_rate_hz: float = 1000.0, sample_rate_hz: float = 15.0) -> np.ndarray:
    """(m, 2) int64 ``[start, stop)`` step indices of the complete windows in ``n_steps`` stream steps."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
        raise InvalidParameterError("n_steps", f"{n_steps!r} is not a step count", allowed="integer >= 0")
    ratio = _check_rates(stream_rate_hz, sample_rate_hz)
    # floor(m·ratio) <= n_steps: m is the number of complete windows.
    m = int(math.floor((int(n_steps) + _BOUNDARY_EPS) / ratio))
    while m > 0 and _boundary(m, ratio) > n_steps:
        m -= 1
    while _boundary(m + 1, ratio) <= n_steps:
        m += 1
    edges = np.floor(np.arange(m + 1, dtype=np.float64) * ratio + _BOUNDARY_EPS).astype(np.int64)
    return np.stack([edges[:-1], edges[1:]], axis=1)


def steps_for_windows(n_windows: int, *, stream_rate_hz: float = 1000.0, sample_rate_hz: float = 15.0) -> int:
    """Stream steps that close the first ``n_windows`` windows (the window boundary ``n_windows``)."""
    return _boundary(int(n_windows), _check_rates(stream_rate_hz, sample_rate_hz))


def window_means(stream: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Mean of ``stream`` rows over each window of a tiling from :func:`window_bounds`: (n, ...) → (m, ...).

    ``bounds`` must tile ``[0, bounds[-1, 1])`` without gaps (each window starts where the previous one
    stops), which every :func:`window_bounds` result does. Units are those of ``stream``.
    """
    arr = np.asarray(stream, dtype=np.float64)
    if len(bounds) == 0:
        return np.zeros((0,) + arr.shape[1:])
    sums = np.add.reduceat(arr[: bounds[-1, 1]], bounds[:, 0], axis=0)
    means: np.ndarray = sums / (bounds[:, 1] - bounds[:, 0]).reshape((-1,) + (1,) * (arr.ndim - 1))
    return means


def window_features(wrench: np.ndarray, *, stream_rate_hz: float = 1000.0, sample_rate_hz: float = 15.0) -> np.ndarray:
    """(n, 6) wrench stream -> (m, 5) window-mean feature samples (module docstring), N and N·m.

    Raises on a wrong shape or a non-finite value (a diverged or unsensed step must not be averaged
    silently into a sample).
    """
    arr = np.asarray(wrench, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise InvalidParameterError("wrench", f"must have shape (n, 6), got {arr.shape}", allowed="(n, 6)")
    if not np.all(np.isfinite(arr)):
        row = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise InvalidParameterError("wrench", f"row {row} is not finite", allowed="finite N and N·m values")
    bounds = window_bounds(arr.shape[0], stream_rate_hz=stream_rate_hz, sample_rate_hz=sample_rate_hz)
    if bounds.shape[0] == 0:
        return np.empty((0, N_FEATURES), dtype=np.float64)
    return window_means(arr[:, FEATURE_COLUMNS], bounds)


# ---- online windows ------------------------------------------------------------------------------------
class SlidingWindow:
    """The online window: a ring buffer of the last ``size`` feature rows and their mean.

    ``push(row)`` takes one (5,) feature row (N, N·m); :meth:`mean` sums the buffer once per call (no
    running-sum drift). Until ``size`` rows have been pushed the mean is over those pushed.
    """

    __slots__ = ("size", "buf", "count", "head")

    def __init__(self, size: int) -> None:
        if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
            raise InvalidParameterError("size", f"{size!r} is not a window length", allowed="integer >= 1 steps")
        self.size = int(size)
        self.buf = np.zeros((self.size, N_FEATURES))
        self.count = 0
        self.head = 0

    @property
    def full(self) -> bool:
        return self.count == self.size

    def push(self, row: np.ndarray) -> None:
        self.buf[self.head] = row
        self.head = (self.head + 1) % self.size
        self.count = min(self.count + 1, self.size)

    def mean(self) -> np.ndarray:
        """(5,) mean of the rows in the window."""
        result: np.ndarray = self.buf[: self.count].sum(axis=0) / max(self.count, 1)
        return result


class StreamingWindow:
    """Online :func:`window_features`: the tiling of :func:`window_bounds`, one :class:`SlidingWindow` per tile.

    ``push(wrench6)`` once per stream step; it returns the (5,) feature mean (N, N·m) on the step that
    closes a window and ``None`` otherwise, so pushing a recording step by step reproduces
    :func:`window_features` on it.
    """

    __slots__ = ("_ratio", "_window", "_steps", "_index", "stream_rate_hz", "sample_rate_hz")

    def __init__(self, *, stream_rate_hz: float = 1000.0, sample_rate_hz: float = 15.0) -> None:
        self._ratio = _check_rates(stream_rate_hz, sample_rate_hz)
        self.stream_rate_hz = float(stream_rate_hz)
        self.sample_rate_hz = float(sample_rate_hz)
        self.reset()

    def reset(self) -> None:
        """Forget the partial window; the next push is step 0 of a new stream."""
        self._steps = 0
        self._index = 0
        self._window = SlidingWindow(_boundary(1, self._ratio))

    @property
    def steps_pushed(self) -> int:
        """Stream steps pushed since construction or :meth:`reset`."""
        return self._steps

    @property
    def samples_emitted(self) -> int:
        """Feature samples returned so far."""
        return self._index

    def push(self, wrench: np.ndarray) -> np.ndarray | None:
        """Add one (6,) wrench step; return the window's (5,) mean when this step closes it."""
        arr = np.asarray(wrench, dtype=np.float64)
        if arr.shape != (6,):
            raise InvalidParameterError("wrench", f"must have shape (6,), got {arr.shape}", allowed="(6,)")
        if not np.all(np.isfinite(arr)):
            raise InvalidParameterError(
                "wrench", f"step {self._steps} is not finite", allowed="finite N and N·m values"
            )
        self._window.push(arr[_COLUMN_INDEX])
        self._steps += 1
        if not self._window.full:
            return None
        mean = self._window.mean()
        self._index += 1
        self._window = SlidingWindow(_boundary(self._index + 1, self._ratio) - _boundary(self._index, self._ratio))
        return mean

"""Feature samples from the 1 kHz force/torque stream (paper Section 3.3).

The LVQ input is (Fx, Fy, Fz, Mx, Mz) in the paper frame (Fig. 1: y insertion axis, x lateral,
z vertical); My is dropped because the line rotates freely about its own axis. Forces are in N,
moments in N·m.

The stream is cut into consecutive windows whose boundaries are ``floor(k · stream_rate / sample_rate)``
(k = 0, 1, ...); a feature sample is the mean of its window. At the defaults (1000 Hz stream, 15 Hz
samples) 20 s = 20000 steps give exactly 300 samples, so 18 probe cases give the paper's 5400.
Windows are 66 or 67 steps long; a trailing partial window is dropped.
"""

from __future__ import annotations

import math

import numpy as np

from learning.errors import InvalidInputError

#: Feature column names, in the order of every ``X`` in :mod:`learning`.
FEATURE_NAMES: tuple[str, ...] = ("Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "Mz_Nm")
#: Wrench columns (Fx, Fy, Fz, Mx, My, Mz) that become the features; My (4) is left out.
FEATURE_COLUMNS: tuple[int, ...] = (0, 1, 2, 3, 5)
N_FEATURES = len(FEATURE_NAMES)
_COLUMN_INDEX = np.array(FEATURE_COLUMNS, dtype=np.intp)

# Boundaries are products of float rates; the tolerance keeps k·1000/15 at k = 300 from landing a hair
# below 20000 for rates whose ratio is not exactly representable.
_BOUNDARY_EPS = 1e-9


def _check_rates(stream_rate_hz: float, sample_rate_hz: float) -> float:
    """Return stream/sample ratio (steps per window) after checking both rates."""
    for field, value in (("stream_rate_hz", stream_rate_hz), ("sample_rate_hz", sample_rate_hz)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InvalidInputError(field, f"{value!r} is not a number", allowed="finite rate > 0 Hz")
        if not math.isfinite(value) or value <= 0:
            raise InvalidInputError(field, f"{value!r} Hz is not a positive rate", allowed="finite rate > 0 Hz")
    if sample_rate_hz > stream_rate_hz:
        raise InvalidInputError(
            "sample_rate_hz",
            f"{sample_rate_hz} Hz exceeds the stream rate {stream_rate_hz} Hz",
            allowed=f"0 < sample_rate_hz <= {stream_rate_hz}",
        )
    return float(stream_rate_hz) / float(sample_rate_hz)


def _boundary(k: int, ratio: float) -> int:
    return int(math.floor(k * ratio + _BOUNDARY_EPS))


def select_features(wrench: np.ndarray) -> np.ndarray:
    """(..., 6) wrench (Fx, Fy, Fz [N], Mx, My, Mz [N·m]) -> (..., 5) features in :data:`FEATURE_NAMES` order."""
    arr = np.asarray(wrench, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != 6:
        raise InvalidInputError(
            "wrench",
            f"last axis must hold 6 components, got shape {arr.shape}",
            allowed="(..., 6)",
        )
    return arr[..., FEATURE_COLUMNS]


def window_bounds(n_steps: int, *, stream_rate_hz: float = 1000.0, sample_rate_hz: float = 15.0) -> np.ndarray:
    """(m, 2) int64 ``[start, stop)`` step indices of the complete windows in ``n_steps`` stream steps."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
        raise InvalidInputError("n_steps", f"{n_steps!r} is not a step count", allowed="integer >= 0")
    ratio = _check_rates(stream_rate_hz, sample_rate_hz)
    # floor(m·ratio) <= n_steps: m is the number of complete windows.
    m = int(math.floor((int(n_steps) + _BOUNDARY_EPS) / ratio))
    while m > 0 and _boundary(m, ratio) > n_steps:
        m -= 1
    while _boundary(m + 1, ratio) <= n_steps:
        m += 1
    edges = np.floor(np.arange(m + 1, dtype=np.float64) * ratio + _BOUNDARY_EPS).astype(np.int64)
    return np.stack([edges[:-1], edges[1:]], axis=1)


def window_features(wrench: np.ndarray, *, stream_rate_hz: float = 1000.0, sample_rate_hz: float = 15.0) -> np.ndarray:
    """(n, 6) wrench stream -> (m, 5) window-mean feature samples (see the module docstring).

    Units are kept: N for forces, N·m for moments. Raises :class:`InvalidInputError` on a wrong shape or
    a non-finite value (a diverged or unsensed step must not be averaged silently into a sample).
    """
    arr = np.asarray(wrench, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise InvalidInputError("wrench", f"must have shape (n, 6), got {arr.shape}", allowed="(n, 6)")
    if not np.all(np.isfinite(arr)):
        row = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise InvalidInputError("wrench", f"row {row} is not finite", allowed="finite N and N·m values")
    bounds = window_bounds(arr.shape[0], stream_rate_hz=stream_rate_hz, sample_rate_hz=sample_rate_hz)
    if bounds.shape[0] == 0:
        return np.empty((0, N_FEATURES), dtype=np.float64)
    features = arr[: bounds[-1, 1], FEATURE_COLUMNS]
    sums = np.add.reduceat(features, bounds[:, 0], axis=0)
    return sums / (bounds[:, 1] - bounds[:, 0])[:, None]


class StreamingWindow:
    """Online :func:`window_features` for the 1 kHz control loop.

    ``push(wrench6)`` once per stream step; it returns the (5,) feature mean (N, N·m) on the step that
    closes a window and ``None`` otherwise. The windows are exactly those of :func:`window_bounds`, so
    pushing a recording step by step reproduces :func:`window_features` on it.
    """

    __slots__ = ("_ratio", "_sum", "_steps", "_start", "_next_stop", "_index", "stream_rate_hz", "sample_rate_hz")

    def __init__(self, *, stream_rate_hz: float = 1000.0, sample_rate_hz: float = 15.0) -> None:
        self._ratio = _check_rates(stream_rate_hz, sample_rate_hz)
        self.stream_rate_hz = float(stream_rate_hz)
        self.sample_rate_hz = float(sample_rate_hz)
        self._sum = np.zeros(N_FEATURES, dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        """Forget the partial window; the next push is step 0 of a new stream."""
        self._sum[:] = 0.0
        self._steps = 0
        self._start = 0
        self._index = 0
        self._next_stop = _boundary(1, self._ratio)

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
            raise InvalidInputError("wrench", f"must have shape (6,), got {arr.shape}", allowed="(6,)")
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError("wrench", f"step {self._steps} is not finite", allowed="finite N and N·m values")
        self._sum += arr[_COLUMN_INDEX]
        self._steps += 1
        if self._steps < self._next_stop:
            return None
        mean = self._sum / (self._next_stop - self._start)
        self._index += 1
        self._start = self._next_stop
        self._next_stop = _boundary(self._index + 1, self._ratio)
        self._sum[:] = 0.0
        return mean

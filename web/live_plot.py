"""The studio's live uPlot of the wrench: its series and a ring buffer of frames pushed at a plot rate."""

from __future__ import annotations

import threading

import numpy as np
import viser
import viser.uplot

#: Seconds of live F/T shown during a take.
LIVE_WINDOW_S = 20.0
#: Live plot refresh rate, Hz (the scene runs at the frame rate; plots need less).
PLOT_RATE_HZ = 10.0
_SERIES = (
    ("Fx", "N", "#d62728"),
    ("Fy", "N", "#2ca02c"),
    ("Fz", "N", "#1f77b4"),
    ("Mx", "N·m", "#9467bd"),
    ("Mz", "N·m", "#ff7f0e"),
)


def force_plot_series() -> tuple[viser.uplot.Series, ...]:
    """uPlot series of a wrench plot: time [s], then Fx, Fy, Fz [N] and Mx, Mz [N·m]."""
    series: list[viser.uplot.Series] = [viser.uplot.Series(label="t [s]")]
    for name, unit, colour in _SERIES:
        series.append(viser.uplot.Series(label=f"{name} [{unit}]", stroke=colour, width=1.5))
    return tuple(series)


class LivePlot:
    """Ring buffer of (t, series...) rows fed by frames, pushed to a uPlot at PLOT_RATE_HZ."""

    def __init__(
        self,
        handle: viser.GuiUplotHandle,
        *,
        columns: int = 6,
        window_s: float = LIVE_WINDOW_S,
        frame_rate_hz: float = 30.0,
    ) -> None:
        self.handle = handle
        self._columns = columns
        self._rows: list[np.ndarray] = []
        self._max_rows = int(window_s * frame_rate_hz)
        self._last_push = -1.0
        self._lock = threading.Lock()

    def clear(self) -> None:
        with self._lock:
            self._rows.clear()

    def add(self, time_s: float, values: np.ndarray) -> None:
        """Append one row (``values`` = one value per series after time)."""
        row = np.concatenate([[time_s], np.asarray(values, dtype=float)])
        with self._lock:
            if self._rows and time_s < self._rows[-1][0]:
                self._rows.clear()
            self._rows.append(row)
            del self._rows[: -self._max_rows]
            due = time_s - self._last_push >= 1.0 / PLOT_RATE_HZ or time_s < self._last_push
            if not due or len(self._rows) < 2:
                return
            self._last_push = time_s
            data = np.stack(self._rows)
        self.handle.data = tuple(data[:, i].copy() for i in range(self._columns))

"""Pacing of a simulation to the wall clock, for interactive use (the studio, a live demo).

Headless runs (training data, experiments, benchmarks) do not pace and run as fast as they can.
"""

from __future__ import annotations

import math
import time

from sim.errors import InvalidParameterError


class RealtimePacer:
    """Sleeps so that simulated time tracks wall time scaled by ``rate_factor``.

    ``rate_factor`` = 1.0 is real time, 2.0 twice as fast, 0.5 slow motion. Call :meth:`wait` with the
    current simulation time (s) after each step or batch of steps; it returns immediately when the
    simulation is behind. If it falls behind by more than ``max_lag_s`` (a pause, a slow frame), the clock
    re-anchors instead of racing to catch up; :attr:`dropped_s` adds up the wall seconds given up that way
    (the real-time factor of a paced run falls short of ``rate_factor`` by them).
    """

    def __init__(self, rate_factor: float = 1.0, *, max_lag_s: float = 0.25) -> None:
        if not 0.0 < rate_factor < math.inf:
            raise InvalidParameterError(
                "rate_factor", f"{rate_factor} must be a positive finite number", allowed="(0, inf)"
            )
        self.rate_factor = float(rate_factor)
        self.max_lag_s = float(max_lag_s)
        self._wall0: float | None = None
        self._sim0 = 0.0
        self.dropped_s = 0.0

    def reset(self) -> None:
        """Forget the anchor; the next :meth:`wait` starts a new pacing run."""
        self._wall0 = None

    def wait(self, sim_time_s: float) -> float:
        """Block until wall time has caught up with ``sim_time_s``; returns the seconds slept."""
        now = time.perf_counter()
        if self._wall0 is None or sim_time_s < self._sim0:
            self._wall0, self._sim0 = now, sim_time_s
            return 0.0
        due = self._wall0 + (sim_time_s - self._sim0) / self.rate_factor
        ahead = due - now
        if ahead > 0.0:
            time.sleep(ahead)
            return ahead
        if -ahead > self.max_lag_s:
            self.dropped_s += -ahead
            self._wall0, self._sim0 = now, sim_time_s
        return 0.0

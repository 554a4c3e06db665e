"""A seeded operator for the probe protocol that pushes like a hand (an :class:`sim.recorder.Operator`)."""

from __future__ import annotations

import math

import numpy as np

from sim.episode import Command, Observation
from sim.protocol import ProbeCase, ProbeProtocol


class ScriptedOperator:
    """A seeded operator that probes like a hand: smooth ramps, low-frequency jitter, varying amplitude.

    Per take it draws an amplitude ``A = push_amplitude_mm · (1 + U(−s, s))`` per axis, a minimum-jerk ramp
    ``A·(10τ³ − 15τ⁴ + 6τ⁵)`` over ``ramp_s`` (τ = t / ramp_s), and three sinusoids per axis with random
    frequencies in the jitter band and random phases (sum normalised to ``jitter_fraction·A`` on a pushed
    axis, ``hold_jitter_mm`` on a held one). The sleeve roll is held at the case's ``±φ0``. The draws come
    from ``rng`` in a fixed order, so the same seed gives the same pushes.
    """

    def __init__(self, protocol: ProbeProtocol | None = None, *, rng: np.random.Generator | int = 0) -> None:
        self.protocol = protocol or ProbeProtocol()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._roll_rad = 0.0
        self._amp_mm = np.zeros(2)
        self._freq_hz = np.zeros((2, 3))
        self._phase = np.zeros((2, 3))
        self._jit_mm = np.zeros(2)
        self._cache_floats()

    def begin_take(self, case: ProbeCase) -> None:
        """Draw this take's amplitude and jitter for ``case``."""
        p = self.protocol
        self._roll_rad = math.radians(case.sleeve_roll_deg)
        spread = self.rng.uniform(-p.amplitude_spread, p.amplitude_spread, size=2)
        self._amp_mm = np.array([case.dx, case.dz], dtype=float) * p.push_amplitude_mm * (1.0 + spread)
        self._freq_hz = self.rng.uniform(p.jitter_low_hz, p.jitter_high_hz, size=(2, 3))
        self._phase = self.rng.uniform(0.0, 2 * np.pi, size=(2, 3))
        # Three unit sinusoids sum to at most 3; scale so the jitter peak is the stated amplitude.
        pushed = np.abs(self._amp_mm) * p.jitter_fraction
        self._jit_mm = np.where(np.array([case.dx, case.dz]) != 0, pushed, p.hold_jitter_mm) / 3.0
        self._cache_floats()

    def _cache_floats(self) -> None:
        # The per-step maths runs on plain floats (three numpy calls on six numbers cost more than the
        # step's own arithmetic); every operation is the one the array form did, in its order.
        self._take: tuple[list[float], list[float], list[list[float]], list[list[float]]] = (
            self._amp_mm.tolist(),
            self._jit_mm.tolist(),
            (2 * np.pi * self._freq_hz).tolist(),
            self._phase.tolist(),
        )

    def _offset_xz_mm(self, take_time_s: float) -> tuple[float, float]:
        tau = min(max(take_time_s / self.protocol.ramp_s, 0.0), 1.0)
        ramp = tau**3 * (10 - 15 * tau + 6 * tau**2)
        amp, jit, omega, phase = self._take
        x, z = (
            amp[i] * ramp
            + jit[i]
            * (
                math.sin(omega[i][0] * take_time_s + phase[i][0])
                + math.sin(omega[i][1] * take_time_s + phase[i][1])
                + math.sin(omega[i][2] * take_time_s + phase[i][2])
            )
            * ramp
            for i in (0, 1)
        )
        return x, z

    def offset_mm(self, take_time_s: float) -> np.ndarray:
        """Commanded line-centre offset (x, z) at ``take_time_s`` into the take, mm."""
        return np.array(self._offset_xz_mm(take_time_s))

    def command(self, take_time_s: float, observation: Observation) -> Command:
        """The command at ``take_time_s`` into the take (line advancing in −y); the script ignores the cell."""
        x_mm, z_mm = self._offset_xz_mm(take_time_s)
        return Command.unchecked((x_mm / 1000.0, 0.0, z_mm / 1000.0), self._roll_rad, True)

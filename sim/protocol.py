"""The human-probe protocol of paper Section 3.3 (Fig. 7/8): 18 labelled cases, and a scripted operator.

Each case holds the sleeve at roll ``+φ0`` or ``−φ0`` while the line advances in −y at 0.01 m/s and the
operator pushes the line centre in x and z with plus, zero or minus. 20 s per case sampled at 15 Hz gives
300 feature samples; 18 cases give the paper's 5400.

Case numbering (identical to the class codec of ``learning/classes.py``, checked by a test; ``sim`` never
imports ``learning``)::

    case = 1 + 6·i_x + 2·i_z + i_φ,   i_x, i_z ∈ {0: −, 1: 0, 2: +},   i_φ ∈ {0: +, 1: −}

Geometry — why takes are re-seated. 20 s at 0.01 m/s is 200 mm of travel, more than twice a sleeve's
length (80 mm for Type A). The recording is therefore a sequence of *takes*: each take starts with the tip
at the sleeve entrance (``Episode.reset``), the operator ramps the push in, and the line advances
compliantly against the contact. A take ends (and the line is re-seated at the entrance) when the tip has
gone ``reseat_depth_fraction`` of the sleeve length, when the episode ends on an event (jammed, escaped,
inserted, diverged), or after ``max_take_s``. So every sample is a contact wrench of the labelled state —
the tip against the entrance or the bore wall, pushed in the case's direction — never a free line outside
the sleeve or a line resting at the sleeve end. Windows never straddle a re-seat; the recorder keeps taking
until the case has its 300 complete windows.

Label audit. Each sample keeps the operator's actual commanded motion (the window mean of the commanded
line offset in x and z, and of the commanded sleeve roll). A sample is flagged when that motion contradicts
the case: an axis the case pushes whose mean push is below ``audit_fraction`` of the nominal amplitude (or
of the wrong sign), an axis the case holds whose mean exceeds it, or a sleeve roll of the wrong sign or
below half of ``φ0``. The scripted operator's ramp-in at the start of every take is flagged this way, which
is right: during the ramp the contact is not yet in the labelled state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from sim.conditions import InitialCondition
from sim.errors import InvalidParameterError

N_CASES = 18
_SIGNS_XZ = (-1, 0, 1)
_SIGNS_PHI = (1, -1)
_TERMINAL_EVENTS = ("inserted", "jammed", "escaped", "diverged")


def case_number(dx: int, dz: int, dphi: int) -> int:
    """Case 1..18 of the motion signs (module table); ``dx, dz ∈ {−1, 0, 1}``, ``dphi ∈ {1, −1}``."""
    if dx not in _SIGNS_XZ or dz not in _SIGNS_XZ or dphi not in _SIGNS_PHI:
        raise InvalidParameterError(
            "case", f"signs ({dx}, {dz}, {dphi}) are not a case", allowed="dx, dz in -1, 0, 1 and dphi in 1, -1"
        )
    return 1 + 6 * _SIGNS_XZ.index(dx) + 2 * _SIGNS_XZ.index(dz) + _SIGNS_PHI.index(dphi)


def case_signs(case: int) -> tuple[int, int, int]:
    """Signs ``(dx, dz, dphi)`` of case ``case`` (1..18)."""
    if isinstance(case, bool) or not isinstance(case, (int, np.integer)) or not 1 <= case <= N_CASES:
        raise InvalidParameterError("case", f"{case!r} is not a probe case", allowed="integers 1..18")
    index = int(case) - 1
    return _SIGNS_XZ[index // 6], _SIGNS_XZ[(index // 2) % 3], _SIGNS_PHI[index % 2]


#: ``CASE_SIGNS[k - 1]`` is ``(dx, dz, dphi)`` of case k; shape (18, 3), int8.
CASE_SIGNS = np.array([case_signs(k) for k in range(1, N_CASES + 1)], dtype=np.int8)


def instruction(case: int) -> str:
    """Operator instruction of a case, e.g. ``"push +x, hold z, sleeve roll −"``."""
    dx, dz, dphi = case_signs(case)
    word = {-1: "push −{}", 0: "hold {}", 1: "push +{}"}
    return f"{word[dx].format('x')}, {word[dz].format('z')}, sleeve roll {'+' if dphi > 0 else '−'}"


@dataclass(frozen=True)
class ProbeCase:
    """One of the 18 cases, as plain data for a human operator's guide (web studio) or a script.

    Attributes:
        number: case 1..18 (= the class label of its samples).
        dx, dz: push direction of the line centre in x and z (−1, 0, +1).
        dphi: sign of the sleeve roll (+1 or −1).
        sleeve_roll_deg: the roll the sleeve arm holds during the case, degrees.
        push_mm: nominal push of the line centre (x, z), mm, in the paper frame.
        text: the instruction shown to the operator.
    """

    number: int
    dx: int
    dz: int
    dphi: int
    sleeve_roll_deg: float
    push_mm: tuple[float, float]
    text: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


#: Parameter ranges of :class:`ProbeProtocol`: (low, high), inclusive.
PROTOCOL_RANGES: dict[str, tuple[float, float]] = {
    "duration_s": (0.1, 600.0),
    "sample_rate_hz": (1.0, 200.0),
    "stream_rate_hz": (100.0, 10000.0),
    "insertion_speed_m_s": (0.001, 0.1),
    "sleeve_roll_deg": (0.5, 10.0),
    "push_amplitude_mm": (0.2, 6.0),
    "amplitude_spread": (0.0, 0.8),
    "ramp_s": (0.05, 3.0),
    "jitter_fraction": (0.0, 0.5),
    "jitter_low_hz": (0.05, 5.0),
    "jitter_high_hz": (0.05, 5.0),
    "hold_jitter_mm": (0.0, 1.0),
    "start_offset_mm": (0.0, 6.0),
    "reseat_depth_fraction": (0.1, 1.0),
    "max_take_s": (0.5, 60.0),
    "audit_fraction": (0.0, 1.0),
}


@dataclass(frozen=True)
class ProbeProtocol:
    """Parameters of the 18-case human probe; defaults are the paper's values where it gives them.

    Attributes:
        duration_s: recorded time per case, s (paper: 20).
        sample_rate_hz: feature sample rate, Hz (paper: 5400 / 18 / 20 = 15).
        stream_rate_hz: control / sensor rate, Hz (paper: 1 kHz).
        insertion_speed_m_s: speed of the line in −y, m/s (paper: 0.01); informational — the episode's
            reference trajectory moves at its own configured speed, recorded beside it.
        sleeve_roll_deg: φ0, the magnitude of the sleeve roll held in every case, degrees (the paper does
            not state it; 3° is within the sleeve arm's roll range and comparable to condition 2).
        push_amplitude_mm: nominal push of the line centre in x and z, mm (several radial clearances, so
            the line presses the wall; the paper's hand push is not quantified).
        amplitude_spread: per-take amplitude varies uniformly within ±this fraction of the nominal.
        ramp_s: duration of the operator's smooth (minimum-jerk) ramp-in at the start of each take, s.
        jitter_fraction: low-frequency hand jitter on a pushed axis, as a fraction of the take amplitude.
        jitter_low_hz, jitter_high_hz: band of the jitter sinusoids, Hz.
        hold_jitter_mm: jitter amplitude on a held (zero) axis, mm.
        start_offset_mm: the tip's initial offset at the entrance, in the case's push direction, mm (0: each
            take starts on the sleeve axis and the operator's push creates the contact).
        reseat_depth_fraction: re-seat the line at the entrance once the tip is this fraction of the sleeve
            length deep.
        max_take_s: longest take before a re-seat, s.
        audit_fraction: a sample's mean push must reach this fraction of ``push_amplitude_mm`` on a pushed
            axis and stay below it on a held axis, or the sample is flagged.
    """

    duration_s: float = 20.0
    sample_rate_hz: float = 15.0
    stream_rate_hz: float = 1000.0
    insertion_speed_m_s: float = 0.01
    sleeve_roll_deg: float = 3.0
    push_amplitude_mm: float = 3.0
    amplitude_spread: float = 0.3
    ramp_s: float = 0.6
    jitter_fraction: float = 0.12
    jitter_low_hz: float = 0.2
    jitter_high_hz: float = 1.5
    hold_jitter_mm: float = 0.15
    start_offset_mm: float = 0.0
    reseat_depth_fraction: float = 0.85
    max_take_s: float = 8.0
    audit_fraction: float = 0.35

    def __post_init__(self) -> None:
        for field, (low, high) in PROTOCOL_RANGES.items():
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidParameterError(
                    field, f"must be a finite number, got {value!r}", allowed=f"[{low:g}, {high:g}]"
                )
            if not low <= value <= high:
                raise InvalidParameterError(field, f"{value:g} is out of range", allowed=f"[{low:g}, {high:g}]")
            object.__setattr__(self, field, float(value))
        if self.jitter_high_hz < self.jitter_low_hz:
            raise InvalidParameterError(
                "jitter_high_hz", "is below jitter_low_hz", allowed=f">= {self.jitter_low_hz:g}"
            )
        if self.stream_rate_hz < 2 * self.sample_rate_hz:
            raise InvalidParameterError(
                "sample_rate_hz",
                "needs at least two stream steps per sample",
                allowed=f"<= {self.stream_rate_hz / 2:g}",
            )
        if self.hold_jitter_mm >= self.audit_fraction * self.push_amplitude_mm and self.hold_jitter_mm > 0:
            raise InvalidParameterError(
                "hold_jitter_mm",
                "would make the held axis look pushed to the audit",
                allowed=f"< {self.audit_fraction * self.push_amplitude_mm:g} mm",
            )

    # ---- derived counts -------------------------------------------------------------------------------
    @property
    def steps_per_sample(self) -> int:
        """Stream steps per feature window (1000 / 15 → 66; see :func:`sample_bounds`)."""
        return int(self.stream_rate_hz // self.sample_rate_hz)

    @property
    def samples_per_case(self) -> int:
        """Feature samples per case: ``round(duration_s · sample_rate_hz)`` (paper: 300)."""
        return int(round(self.duration_s * self.sample_rate_hz))

    @property
    def total_samples(self) -> int:
        """Samples of the whole protocol (paper: 5400)."""
        return N_CASES * self.samples_per_case

    # ---- cases --------------------------------------------------------------------------------------
    def case(self, number: int) -> ProbeCase:
        """The plain-data description of case ``number`` (1..18)."""
        dx, dz, dphi = case_signs(number)
        return ProbeCase(
            number=int(number),
            dx=dx,
            dz=dz,
            dphi=dphi,
            sleeve_roll_deg=dphi * self.sleeve_roll_deg,
            push_mm=(dx * self.push_amplitude_mm, dz * self.push_amplitude_mm),
            text=instruction(number),
        )

    def cases(self) -> tuple[ProbeCase, ...]:
        return tuple(self.case(k) for k in range(1, N_CASES + 1))

    def take_condition(self, number: int) -> InitialCondition:
        """Initial condition of every take of a case: tip at the entrance, sleeve at ``dphi·φ0``."""
        dx, dz, dphi = case_signs(number)
        return InitialCondition(
            x_offset_mm=dx * self.start_offset_mm,
            z_offset_mm=dz * self.start_offset_mm,
            sleeve_roll_deg=dphi * self.sleeve_roll_deg,
        )

    def take_should_end(
        self, *, take_time_s: float, insertion_depth_m: float, sleeve_length_m: float, event: str | None
    ) -> bool:
        """Whether the current take ends (and the line is re-seated at the entrance)."""
        return (
            event in _TERMINAL_EVENTS
            or take_time_s >= self.max_take_s
            or insertion_depth_m >= self.reseat_depth_fraction * sleeve_length_m
        )

    # ---- audit -----------------------------------------------------------------------------------------
    def audit(self, number: int, motion_mm: np.ndarray, roll_deg: np.ndarray) -> AuditResult:
        """Flag samples whose commanded motion contradicts case ``number``.

        Args:
            motion_mm: (m, 2) window means of the commanded line offset (x, z), mm, one row per sample.
            roll_deg: (m,) window means of the commanded sleeve roll, degrees.
        """
        motion = np.asarray(motion_mm, dtype=float).reshape(-1, 2)
        roll = np.asarray(roll_deg, dtype=float).reshape(-1)
        if roll.shape[0] != motion.shape[0]:
            raise InvalidParameterError(
                "roll_deg", f"has {roll.shape[0]} rows for {motion.shape[0]} samples", allowed="one row per sample"
            )
        dx, dz, dphi = case_signs(number)
        threshold = self.audit_fraction * self.push_amplitude_mm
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
        bad_roll = dphi * roll < 0.5 * self.sleeve_roll_deg
        for i in np.flatnonzero(bad_roll):
            reasons[i] += f"roll: {roll[i]:+.2f}°, case wants {'+' if dphi > 0 else '−'}{self.sleeve_roll_deg:g}°; "
        flags |= bad_roll
        return AuditResult(case=int(number), flagged=flags, reasons=tuple(r.rstrip("; ") for r in reasons))

    # ---- (de)serialisation -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ProbeProtocol:
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise InvalidParameterError(unknown[0], "is not a protocol parameter", allowed=", ".join(names))
        return cls(**dict(data))


@dataclass(frozen=True)
class AuditResult:
    """Label audit of one case: ``flagged[i]`` and a human-readable ``reasons[i]`` ("" when fine)."""

    case: int
    flagged: np.ndarray
    reasons: tuple[str, ...]

    @property
    def n_flagged(self) -> int:
        return int(np.count_nonzero(self.flagged))


def sample_bounds(n_steps: int, *, stream_rate_hz: float = 1000.0, sample_rate_hz: float = 15.0) -> np.ndarray:
    """(m, 2) ``[start, stop)`` step indices of the complete feature windows of an ``n_steps`` stream.

    Window k covers ``[floor(k·r), floor((k+1)·r))`` with ``r = stream_rate_hz / sample_rate_hz`` steps, so
    windows tile the stream with no gap and 20 s at 1 kHz give exactly 300 windows at 15 Hz; this is the
    same tiling as ``learning.features.window_bounds`` (a test checks they agree).
    """
    ratio = stream_rate_hz / sample_rate_hz
    edges = np.floor(np.arange(int(n_steps / ratio) + 3) * ratio + 1e-9).astype(np.int64)
    count = int(np.count_nonzero(edges[1:] <= n_steps))
    edges = edges[: count + 1]
    return np.stack([edges[:-1], edges[1:]], axis=1) if count else np.zeros((0, 2), dtype=np.int64)


def window_means(stream: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Mean of ``stream`` rows over each ``[start, stop)`` window: (n, d) → (m, d)."""
    stream = np.asarray(stream, dtype=float)
    if len(bounds) == 0:
        return np.zeros((0,) + stream.shape[1:])
    csum = np.concatenate([np.zeros((1,) + stream.shape[1:]), np.cumsum(stream, axis=0)])
    lengths = (bounds[:, 1] - bounds[:, 0]).reshape((-1,) + (1,) * (stream.ndim - 1))
    return (csum[bounds[:, 1]] - csum[bounds[:, 0]]) / lengths


class ScriptedOperator:
    """A seeded operator that probes like a hand: smooth ramps, low-frequency jitter, varying amplitude.

    Per take it draws an amplitude ``A = push_amplitude_mm · (1 + U(−s, s))`` per axis, a minimum-jerk ramp
    ``A·(10τ³ − 15τ⁴ + 6τ⁵)`` over ``ramp_s`` (τ = t / ramp_s), and three sinusoids per axis with random
    frequencies in the jitter band and random phases (sum normalised to ``jitter_fraction·A`` on a pushed
    axis, ``hold_jitter_mm`` on a held one). The sleeve roll is held at the case's ``±φ0``.
    """

    def __init__(self, protocol: ProbeProtocol | None = None, *, rng: np.random.Generator | int = 0) -> None:
        self.protocol = protocol or ProbeProtocol()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._case = 1
        self._amp_mm = np.zeros(2)
        self._freq_hz = np.zeros((2, 3))
        self._phase = np.zeros((2, 3))
        self._jit_mm = np.zeros(2)

    def begin_take(self, case: int) -> None:
        """Draw this take's amplitude and jitter for case ``case``."""
        p = self.protocol
        dx, dz, _ = case_signs(case)
        self._case = int(case)
        spread = self.rng.uniform(-p.amplitude_spread, p.amplitude_spread, size=2)
        self._amp_mm = np.array([dx, dz], dtype=float) * p.push_amplitude_mm * (1.0 + spread)
        self._freq_hz = self.rng.uniform(p.jitter_low_hz, p.jitter_high_hz, size=(2, 3))
        self._phase = self.rng.uniform(0.0, 2 * np.pi, size=(2, 3))
        # Three unit sinusoids sum to at most 3; scale so the jitter peak is the stated amplitude.
        pushed = np.abs(self._amp_mm) * p.jitter_fraction
        self._jit_mm = np.where(np.array([dx, dz]) != 0, pushed, p.hold_jitter_mm) / 3.0

    def offset_mm(self, take_time_s: float) -> np.ndarray:
        """Commanded line-centre offset (x, z) at ``take_time_s`` into the take, mm."""
        tau = min(max(take_time_s / self.protocol.ramp_s, 0.0), 1.0)
        ramp = tau**3 * (10 - 15 * tau + 6 * tau**2)
        jitter = self._jit_mm * np.sin(2 * np.pi * self._freq_hz * take_time_s + self._phase).sum(axis=1)
        return self._amp_mm * ramp + jitter * ramp

    def sleeve_roll_rad(self) -> float:
        """Commanded sleeve roll of the current case, rad."""
        return math.radians(self.protocol.case(self._case).sleeve_roll_deg)

    def command(self, take_time_s: float):
        """The :class:`sim.episode.Command` for this instant of the take (line advancing in −y)."""
        from sim.episode import Command  # the cell module is heavy; import when stepping

        x_mm, z_mm = self.offset_mm(take_time_s)
        return Command(
            line_offset_m=(x_mm / 1000.0, 0.0, z_mm / 1000.0), sleeve_roll_rad=self.sleeve_roll_rad(), advance=True
        )

"""The human-probe protocol of paper Section 3.3 (Fig. 7/8): its parameters and its 18 cases.

A probe *case* is the instruction that records one contact class (label 1..18, :mod:`sim.contact_state`):
the sleeve held at roll ``+φ0`` or ``−φ0`` while the line advances in −y and the operator pushes the line
centre in x and z with plus, zero or minus. 20 s per case sampled at 15 Hz gives 300 feature samples;
18 cases give the paper's 5400. A case is recorded as a sequence of *takes*, each starting with the tip at
the sleeve entrance (:meth:`ProbeProtocol.take_condition`) and ending by :meth:`ProbeProtocol.take_should_end`
(``docs/FINDINGS.md`` explains why the line is re-seated); the first ``settle_s`` of a take, while the
push builds up and the tip reaches the wall, give no samples. Errors are :class:`sim.errors.InvalidParameterError`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from sim.conditions import InitialCondition
from sim.contact_state import CLASSES, instruction, motion_of
from sim.errors import InvalidParameterError

#: Episode events that end a take.
TERMINAL_EVENTS = ("inserted", "jammed", "escaped", "diverged")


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
    "settle_s": (0.0, 10.0),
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
        settle_s: the first ``settle_s`` of every take give no samples, s: the operator's ramp-in and the
            tip's approach to the wall, during which the contact is not yet the case's state
            (``docs/FINDINGS.md``, "Settling at the start of every take").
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
    settle_s: float = 1.0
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
        if self.settle_s + 1.0 / self.sample_rate_hz > self.max_take_s:
            raise InvalidParameterError(
                "settle_s",
                "leaves no complete window before a take times out",
                allowed=f"<= max_take_s - 1/sample_rate_hz = {self.max_take_s - 1.0 / self.sample_rate_hz:g} s",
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
    def settle_steps(self) -> int:
        """Stream steps at the start of every take that give no samples: ``round(settle_s · stream_rate_hz)``."""
        return int(round(self.settle_s * self.stream_rate_hz))

    @property
    def samples_per_case(self) -> int:
        """Feature samples per case: ``round(duration_s · sample_rate_hz)`` (paper: 300)."""
        return int(round(self.duration_s * self.sample_rate_hz))

    @property
    def total_samples(self) -> int:
        """Samples of the whole protocol (paper: 5400)."""
        return len(CLASSES) * self.samples_per_case

    # ---- cases --------------------------------------------------------------------------------------
    def case(self, label: int) -> ProbeCase:
        """The plain-data description of the case that records class ``label`` (1..18)."""
        dx, dz, dphi = motion_of(label)
        return ProbeCase(
            number=int(label),
            dx=dx,
            dz=dz,
            dphi=dphi,
            sleeve_roll_deg=dphi * self.sleeve_roll_deg,
            push_mm=(dx * self.push_amplitude_mm, dz * self.push_amplitude_mm),
            text=instruction(label),
        )

    def take_condition(self, label: int) -> InitialCondition:
        """Initial condition of every take of a case: tip at the entrance, sleeve at ``dphi·φ0``."""
        dx, dz, dphi = motion_of(label)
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
            event in TERMINAL_EVENTS
            or take_time_s >= self.max_take_s
            or insertion_depth_m >= self.reseat_depth_fraction * sleeve_length_m
        )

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

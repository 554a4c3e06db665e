"""Parameters of the discrete-event controller (:mod:`sim.discrete_event`), with their allowed ranges."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from sim.errors import InvalidParameterError

#: Ranges of :class:`ControllerConfig` fields: (low, high), inclusive.
CONFIG_RANGES: dict[str, tuple[float, float]] = {
    "rate_hz": (0.5, 500.0),
    "sample_rate_hz": (1.0, 500.0),
    "stream_rate_hz": (100.0, 10000.0),
    "contact_force_N": (0.0, 200.0),
    "deadband_force_N": (0.0, 200.0),
    "max_offset_mm": (0.0, 20.0),
    "max_roll_deg": (0.0, 20.0),
    "roll_gain_deg_per_Nm": (0.0, 100.0),
    "roll_step_max_deg": (0.0, 5.0),
    "roll_moment_deadband_Nm": (0.0, 10.0),
    "roll_min_depth_mm": (0.0, 1000.0),
    "hold_moment_Nm": (0.0, 10.0),
}
#: Where the roll step comes from (:mod:`sim.discrete_event`).
ROLL_SOURCES = ("entrance_moment", "class")


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of the discrete-event controller.

    Attributes:
        rate_hz: discrete events per second (default 15: one decision per feature window, as trained).
        sample_rate_hz: feature window length is ``1 / sample_rate_hz`` s — must match the training data.
        stream_rate_hz: control rate of the observations, Hz.
        contact_force_N: |F| that declares contact (approach → contact), N.
        deadband_force_N: below this window lateral force sqrt(Fx² + Fz²) nothing is corrected, N.
        max_offset_mm: clamp of |x_d| per axis (x, z), mm.
        max_roll_deg: clamp of |commanded sleeve roll|, degrees.
        roll_source: ``"entrance_moment"`` (roll from the moment about the sleeve entrance) or ``"class"``
            (the correction table's roll column, the paper's rule); see :mod:`sim.discrete_event`.
        roll_gain_deg_per_Nm: roll step per unit moment about the entrance, degrees per N·m.
        roll_step_max_deg: largest roll step of one event from the entrance moment, degrees.
        roll_moment_deadband_Nm: below this |moment about the entrance| the roll is left alone, N·m.
        roll_min_depth_mm: the entrance moment steers the roll only once the tip is this deep, mm.
        hold_moment_Nm: the reference holds while |moment about the entrance| exceeds this, N·m (0: never).
    """

    rate_hz: float = 15.0
    sample_rate_hz: float = 15.0
    stream_rate_hz: float = 1000.0
    contact_force_N: float = 0.5
    deadband_force_N: float = 0.6
    max_offset_mm: float = 6.0
    max_roll_deg: float = 8.0
    roll_source: str = "entrance_moment"
    roll_gain_deg_per_Nm: float = 4.0
    roll_step_max_deg: float = 0.45
    roll_moment_deadband_Nm: float = 0.01
    roll_min_depth_mm: float = 4.0
    hold_moment_Nm: float = 0.03

    def __post_init__(self) -> None:
        for name, (low, high) in CONFIG_RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
                raise InvalidParameterError(name, f"{value!r} is out of range", allowed=f"[{low:g}, {high:g}]")
            object.__setattr__(self, name, float(value))
        if self.roll_source not in ROLL_SOURCES:
            raise InvalidParameterError(
                "roll_source", f"{self.roll_source!r} is not a roll source", allowed=", ".join(ROLL_SOURCES)
            )

    @property
    def window_steps(self) -> int:
        return max(1, int(self.stream_rate_hz // self.sample_rate_hz))

    def event_step(self, k: int) -> int:
        """Step count of the k-th discrete event, ``floor(k · stream_rate_hz / rate_hz)`` (k >= 1): at equal
        rates the events fall exactly on the feature-window boundaries of the training data."""
        return max(k, int(math.floor(k * self.stream_rate_hz / self.rate_hz + 1e-9)))

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ControllerConfig:
        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - names)
        if unknown:
            raise InvalidParameterError(unknown[0], "is not a controller parameter", allowed=", ".join(sorted(names)))
        return cls(**dict(data))

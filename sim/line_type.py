"""Line types: the electric line and its matching sleeve, as parameters.

A :class:`LineType` is what a user edits and what the API stores. It is plain data with units in every
name (lengths in mm in files and the API, SI inside the physics); :mod:`sim.cell` turns it into a MuJoCo
model. JSON files hold exactly the dataclass fields, nothing more and nothing less.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from sim.errors import InvalidParameterError
from sim.json_text import parse_json

#: Allowed ranges of each numeric field: (low, high, low_inclusive). Upper bounds are inclusive.
FIELD_RANGES: dict[str, tuple[float, float, bool]] = {
    "outer_diameter_mm": (5.0, 40.0, True),
    "bending_stiffness_Nm2": (0.05, 2000.0, True),
    "linear_density_kg_m": (0.02, 5.0, True),
    "friction": (0.0, 1.5, True),
    "clearance_mm": (0.0, 5.0, False),
    "sleeve_length_mm": (20.0, 400.0, True),
}

#: How many outer diameters the sleeve must at least be long, so that "inserted" means something.
MIN_SLEEVE_LENGTH_DIAMETERS = 2.0
#: Largest name length; names are shown in tables and used as identifiers in the API.
MAX_NAME_LENGTH = 64


def _describe(field: str) -> str:
    low, high, inclusive = FIELD_RANGES[field]
    return f"{'[' if inclusive else '('}{low:g}, {high:g}]"


@dataclass(frozen=True)
class LineType:
    """An electric line and the sleeve it is inserted into.

    Attributes:
        name: identifier shown to users (1..64 printable characters).
        outer_diameter_mm: outer diameter of the insulated line, mm.
        bending_stiffness_Nm2: flexural rigidity EI of the line, N·m².
        linear_density_kg_m: mass per length of the line, kg/m.
        friction: Coulomb friction coefficient between line and sleeve (dimensionless).
        clearance_mm: diametral clearance, sleeve inner diameter minus line outer diameter, mm (> 0).
        sleeve_length_mm: length of the sleeve along the insertion axis, mm.
    """

    name: str
    outer_diameter_mm: float
    bending_stiffness_Nm2: float
    linear_density_kg_m: float
    friction: float
    clearance_mm: float
    sleeve_length_mm: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise InvalidParameterError("name", "must be a non-empty string", allowed="1..64 characters")
        if len(self.name) > MAX_NAME_LENGTH or not self.name.isprintable():
            raise InvalidParameterError(
                "name",
                f"{self.name!r} is too long or not printable",
                allowed=f"1..{MAX_NAME_LENGTH} printable characters",
            )
        for field, (low, high, inclusive) in FIELD_RANGES.items():
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidParameterError(
                    field, f"must be a number, got {type(value).__name__}", allowed=_describe(field)
                )
            if not math.isfinite(value):
                raise InvalidParameterError(field, f"must be finite, got {value}", allowed=_describe(field))
            below = value < low if inclusive else value <= low
            if below or value > high:
                raise InvalidParameterError(field, f"{value:g} is out of range", allowed=_describe(field))
            object.__setattr__(self, field, float(value))
        if self.sleeve_length_mm < MIN_SLEEVE_LENGTH_DIAMETERS * self.outer_diameter_mm:
            raise InvalidParameterError(
                "sleeve_length_mm",
                f"{self.sleeve_length_mm:g} mm is shorter than {MIN_SLEEVE_LENGTH_DIAMETERS:g} outer diameters",
                allowed=f">= {MIN_SLEEVE_LENGTH_DIAMETERS * self.outer_diameter_mm:g} mm for this diameter",
            )
        if self.clearance_mm >= self.outer_diameter_mm / 2:
            raise InvalidParameterError(
                "clearance_mm",
                f"{self.clearance_mm:g} mm is not a sleeve fit for a {self.outer_diameter_mm:g} mm line",
                allowed=f"(0, {self.outer_diameter_mm / 2:g}) mm",
            )

    # Derived SI quantities used by the physics.
    @property
    def radius_m(self) -> float:
        """Outer radius of the line, m."""
        return self.outer_diameter_mm / 2000.0

    @property
    def sleeve_inner_radius_m(self) -> float:
        """Inner radius of the sleeve bore, m (line radius + half the diametral clearance)."""
        return (self.outer_diameter_mm + self.clearance_mm) / 2000.0

    @property
    def sleeve_length_m(self) -> float:
        """Sleeve length along the insertion axis, m."""
        return self.sleeve_length_mm / 1000.0

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: exactly the dataclass fields."""
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LineType:
        """Build from a mapping with exactly the dataclass keys; errors name the offending key."""
        if not isinstance(data, Mapping):
            raise InvalidParameterError("line", f"must be a JSON object, got {type(data).__name__}")
        expected = [f.name for f in fields(cls)]
        missing = [k for k in expected if k not in data]
        if missing:
            raise InvalidParameterError(missing[0], "is missing", allowed=f"keys {', '.join(expected)}")
        unknown = sorted(set(data) - set(expected))
        if unknown:
            raise InvalidParameterError(unknown[0], "is not a line-type field", allowed=f"keys {', '.join(expected)}")
        return cls(**{k: data[k] for k in expected})

    @classmethod
    def from_json(cls, text: str) -> LineType:
        return cls.from_dict(parse_json(text))

    @classmethod
    def from_file(cls, path: str | Path) -> LineType:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InvalidParameterError("file", f"cannot read {path}: {exc}") from None
        return cls.from_dict(parse_json(text, source=str(path)))

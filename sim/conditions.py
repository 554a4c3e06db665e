"""Initial conditions of an insertion (paper Fig. 9): where the line tip touches the sleeve entrance.

An :class:`InitialCondition` offsets the line tip from the sleeve axis (x lateral, z vertical, mm) and
rolls the sleeve about the x axis (degrees). Every episode starts with the tip touching the entrance.
The three conditions of the paper are approximated as one pure lateral offset, one sleeve roll, and a
combined one; any other condition can be given as JSON ``{"x_offset_mm", "z_offset_mm", "sleeve_roll_deg"}``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from sim.errors import InvalidParameterError
from sim.json_text import parse_json

#: Allowed magnitude of each field; beyond these the tip would not touch the entrance at all.
CONDITION_LIMITS: dict[str, float] = {"x_offset_mm": 6.0, "z_offset_mm": 6.0, "sleeve_roll_deg": 10.0}


@dataclass(frozen=True)
class InitialCondition:
    """Initial relative pose between line tip and sleeve entrance.

    Attributes:
        x_offset_mm: lateral offset of the line tip from the sleeve axis, mm (+x to the right of the axis).
        z_offset_mm: vertical offset of the line tip from the sleeve axis, mm (+z up).
        sleeve_roll_deg: sleeve roll φ about the x axis, degrees (right-handed).
    """

    x_offset_mm: float = 0.0
    z_offset_mm: float = 0.0
    sleeve_roll_deg: float = 0.0

    def __post_init__(self) -> None:
        for field, limit in CONDITION_LIMITS.items():
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidParameterError(
                    field, f"must be a number, got {type(value).__name__}", allowed=f"[-{limit:g}, {limit:g}]"
                )
            if not math.isfinite(value) or abs(value) > limit:
                raise InvalidParameterError(field, f"{value} is out of range", allowed=f"[-{limit:g}, {limit:g}]")
            object.__setattr__(self, field, float(value))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> InitialCondition:
        if not isinstance(data, Mapping):
            raise InvalidParameterError("condition", f"must be a JSON object, got {type(data).__name__}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise InvalidParameterError(unknown[0], "is not a condition field", allowed=f"keys {', '.join(names)}")
        return cls(**{k: data[k] for k in names if k in data})

    @classmethod
    def from_json(cls, text: str) -> InitialCondition:
        return cls.from_dict(parse_json(text))


#: The paper's three initial conditions (Fig. 9), as reproduced in this cell.
PAPER_CONDITIONS: dict[int, InitialCondition] = {
    1: InitialCondition(x_offset_mm=4.0, z_offset_mm=0.0, sleeve_roll_deg=0.0),
    2: InitialCondition(x_offset_mm=0.0, z_offset_mm=0.0, sleeve_roll_deg=5.0),
    3: InitialCondition(x_offset_mm=-3.0, z_offset_mm=2.0, sleeve_roll_deg=-3.0),
}


def get_condition(spec: int | str | Path) -> InitialCondition:
    """Condition ``1``, ``2`` or ``3`` of the paper, or a condition JSON file by path (CLI use only)."""
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        number = int(spec)
        if number not in PAPER_CONDITIONS:
            raise InvalidParameterError("condition", f"{number} is not a paper condition", allowed="1, 2, 3")
        return PAPER_CONDITIONS[number]
    path = Path(spec)
    if not path.exists():
        raise InvalidParameterError(
            "condition", f"{str(spec)!r} is neither 1, 2, 3 nor a JSON file", allowed="1, 2, 3 or a .json file"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidParameterError("file", f"cannot read {path}: {exc}") from None
    return InitialCondition.from_dict(parse_json(text, source=str(path)))

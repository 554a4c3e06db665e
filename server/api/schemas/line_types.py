"""Line-type schemas (lengths in mm, EI in N·m², density in kg/m; ranges are LineType's)."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from server.api.schemas.common import SegmentName, StrictModel
from sim.line_type import FIELD_RANGES


def _ranged(field: str, default: Any = ...) -> Any:
    """A pydantic ``Field`` with ``sim.line_type.FIELD_RANGES[field]`` as its bounds."""
    low, high, inclusive = FIELD_RANGES[field]
    return Field(default, ge=low, le=high) if inclusive else Field(default, gt=low, le=high)


class LineTypeCreate(StrictModel):
    name: SegmentName
    outer_diameter_mm: float = _ranged("outer_diameter_mm")
    bending_stiffness_Nm2: float = _ranged("bending_stiffness_Nm2")
    linear_density_kg_m: float = _ranged("linear_density_kg_m")
    friction: float = _ranged("friction")
    clearance_mm: float = _ranged("clearance_mm")
    sleeve_length_mm: float = _ranged("sleeve_length_mm")


class LineTypeUpdate(StrictModel):
    name: SegmentName | None = None
    outer_diameter_mm: float | None = _ranged("outer_diameter_mm", None)
    bending_stiffness_Nm2: float | None = _ranged("bending_stiffness_Nm2", None)
    linear_density_kg_m: float | None = _ranged("linear_density_kg_m", None)
    friction: float | None = _ranged("friction", None)
    clearance_mm: float | None = _ranged("clearance_mm", None)
    sleeve_length_mm: float | None = _ranged("sleeve_length_mm", None)


class LineTypePublic(LineTypeCreate):
    """A stored or built-in line type: the parameters of :class:`LineTypeCreate` and whether it is built in."""

    builtin: bool

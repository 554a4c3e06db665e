"""Line-type schemas (lengths in mm, EI in N·m², density in kg/m; ranges are LineType's).

A new name (:class:`LineTypeCreate`, a rename in :class:`LineTypeUpdate`) follows
:data:`~server.api.schemas.common.NewSegmentName` and may not differ from a built-in name only by case
(``"a"`` next to ``"A"``): a 422 naming ``name``. The same name as a built-in is the service's 409.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, Field
from pydantic_core import PydanticCustomError

from server.api.schemas.common import SEGMENT_NAME_RULE, NewSegmentName, StrictModel
from server.services.common import name_key
from sim.catalog import builtin_lines
from sim.line_type import FIELD_RANGES


def _ranged(field: str, default: Any = ...) -> Any:
    """A pydantic ``Field`` with ``sim.line_type.FIELD_RANGES[field]`` as its bounds."""
    low, high, inclusive = FIELD_RANGES[field]
    return Field(default, ge=low, le=high) if inclusive else Field(default, gt=low, le=high)


def _not_a_builtin_lookalike(name: str) -> str:
    """``name`` unless it is a built-in name in another case (raises a pydantic ``name`` error then)."""
    for builtin in builtin_lines():
        if name != builtin and name_key(name) == name_key(builtin):
            raise PydanticCustomError(
                "name",
                "differs from the built-in line type '{builtin}' only by case",
                {"builtin": builtin, "allowed": f"{SEGMENT_NAME_RULE}, not a built-in name in another case"},
            )
    return name


#: A line-type name a request creates (also inside a run's, sweep's or study's line object).
NewLineName = Annotated[NewSegmentName, AfterValidator(_not_a_builtin_lookalike)]


class LineTypeCreate(StrictModel):
    name: NewLineName
    outer_diameter_mm: float = _ranged("outer_diameter_mm")
    bending_stiffness_Nm2: float = _ranged("bending_stiffness_Nm2")
    linear_density_kg_m: float = _ranged("linear_density_kg_m")
    friction: float = _ranged("friction")
    clearance_mm: float = _ranged("clearance_mm")
    sleeve_length_mm: float = _ranged("sleeve_length_mm")


class LineTypeUpdate(StrictModel):
    name: NewLineName | None = None
    outer_diameter_mm: float | None = _ranged("outer_diameter_mm", None)
    bending_stiffness_Nm2: float | None = _ranged("bending_stiffness_Nm2", None)
    linear_density_kg_m: float | None = _ranged("linear_density_kg_m", None)
    friction: float | None = _ranged("friction", None)
    clearance_mm: float | None = _ranged("clearance_mm", None)
    sleeve_length_mm: float | None = _ranged("sleeve_length_mm", None)


class LineTypePublic(BaseModel):
    """A stored or built-in line type: the parameters of :class:`LineTypeCreate` and whether it is built in.

    A response, so not held to the request rules (a line type stored before them still reads back).
    """

    name: str
    outer_diameter_mm: float
    bending_stiffness_Nm2: float
    linear_density_kg_m: float
    friction: float
    clearance_mm: float
    sleeve_length_mm: float
    builtin: bool

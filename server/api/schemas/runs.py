"""Run and sweep schemas; lines are names or LineType objects, conditions 1..3 or condition objects."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from pydantic import BaseModel, Field, computed_field, field_serializer, field_validator, model_validator
from pydantic_core import PydanticCustomError

from server.api.schemas.common import NewName, ORMModel, SeedField, SegmentName, StrictModel
from server.api.schemas.line_types import LineTypeCreate
from server.workflows.seeds import MAX_SEED
from sim.conditions import CONDITION_LIMITS, PAPER_CONDITIONS


def _limited(field: str) -> Any:
    """A pydantic ``Field`` (default 0) bounded by ``± sim.conditions.CONDITION_LIMITS[field]``."""
    return Field(0.0, ge=-CONDITION_LIMITS[field], le=CONDITION_LIMITS[field])


class ConditionCreate(StrictModel):
    """An initial condition (mm, mm, degrees); fields left out are 0, but at least one must be given:
    ``{}`` is far more likely a client's bug than a way to ask for the centred start."""

    x_offset_mm: float = _limited("x_offset_mm")
    z_offset_mm: float = _limited("z_offset_mm")
    sleeve_roll_deg: float = _limited("sleeve_roll_deg")

    @model_validator(mode="after")
    def _not_empty(self) -> ConditionCreate:
        if not self.model_fields_set:
            raise PydanticCustomError(
                "empty",
                "a condition object needs at least one field",
                {"allowed": ", ".join(CONDITION_LIMITS) + " (the others default to 0)"},
            )
        return self


LineSpec = SegmentName | LineTypeCreate
ConditionSpec = Annotated[int, Field(ge=min(PAPER_CONDITIONS), le=max(PAPER_CONDITIONS))] | ConditionCreate


def spec_value(value: Any) -> Any:
    """A LineSpec/ConditionSpec as the services take it (name/number or plain dict)."""
    return value.model_dump() if isinstance(value, BaseModel) else value


class RunCreate(StrictModel):
    model_id: str = Field(min_length=1, max_length=64)
    line: LineSpec
    condition: ConditionSpec
    seed: int = SeedField


class RunPublic(ORMModel):
    id: str
    model_id: str
    line_name: str
    line_params: dict[str, Any]
    condition: dict[str, Any]
    seed: int
    mode: str
    status: str = Field(description="queued | running | succeeded | failed (execution, not outcome)")
    error: str | None
    success: bool | None
    event: str | None
    insertion_time_s: float | None
    final_depth_m: float | None
    max_force_N: float | None
    sweep_id: str | None
    job_id: str | None
    code_version: str
    created_at: datetime
    finished_at: datetime | None

    # Numbers as people read them: the 1 kHz control step, 10 µm, 0.01 N (the stored row keeps them all).
    @field_serializer("insertion_time_s")
    def _time_at_control_step(self, value: float | None) -> float | None:
        return None if value is None else round(value, 3)

    @field_serializer("final_depth_m")
    def _depth_m(self, value: float | None) -> float | None:
        return None if value is None else round(value, 5)

    @field_serializer("max_force_N")
    def _force(self, value: float | None) -> float | None:
        return None if value is None else round(value, 2)

    @computed_field(description="final_depth_m in mm, 0.01 mm")  # type: ignore[prop-decorator]
    @property
    def final_depth_mm(self) -> float | None:
        return None if self.final_depth_m is None else round(self.final_depth_m * 1000.0, 2)


class RunDetail(RunPublic):
    timeline: list[Any]
    has_trace: bool


def distinct_specs(values: list[Any]) -> list[Any]:
    """``values`` unchanged if no two are the same (line types by name, other specs by value); else a
    ``repeated`` validation error naming the repeat."""
    seen: list[Any] = []
    for value in values:
        key = value.name if isinstance(value, LineTypeCreate) else spec_value(value)
        if key in seen:
            raise PydanticCustomError("repeated", "repeats {value}", {"value": repr(key), "allowed": "distinct values"})
        seen.append(key)
    return values


class SweepCreate(StrictModel):
    model_ids: list[Annotated[str, Field(min_length=1, max_length=64)]] = Field(min_length=1, max_length=20)
    lines: list[LineSpec] = Field(min_length=1, max_length=50)
    conditions: list[ConditionSpec] = Field(min_length=1, max_length=50)
    seeds: list[Annotated[int, Field(ge=0, le=MAX_SEED)]] = Field(min_length=1, max_length=1000)
    name: NewName | None = None

    @field_validator("model_ids", "lines", "conditions", "seeds")
    @classmethod
    def _distinct(cls, values: list[Any]) -> list[Any]:
        """The grid must not repeat a task: every axis holds distinct values (lines by name)."""
        return distinct_specs(values)


class SweepPublic(ORMModel):
    id: str
    name: str
    spec: dict[str, Any]
    status: str
    n_tasks: int
    n_done: int
    summary: list[Any]
    job_id: str | None
    created_at: datetime
    finished_at: datetime | None

"""Run and sweep schemas; lines are names or LineType objects, conditions 1..3 or condition objects."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Union

from pydantic import BaseModel, Field

from server.api.schemas.common import ORMModel, SeedField, StrictModel
from server.api.schemas.line_types import LineTypeCreate
from server.workflows.seeds import MAX_SEED
from sim.conditions import CONDITION_LIMITS, PAPER_CONDITIONS


def _limited(field: str) -> Any:
    """A pydantic ``Field`` (default 0) bounded by ``± sim.conditions.CONDITION_LIMITS[field]``."""
    return Field(0.0, ge=-CONDITION_LIMITS[field], le=CONDITION_LIMITS[field])


class ConditionCreate(StrictModel):
    x_offset_mm: float = _limited("x_offset_mm")
    z_offset_mm: float = _limited("z_offset_mm")
    sleeve_roll_deg: float = _limited("sleeve_roll_deg")


LineSpec = Union[Annotated[str, Field(min_length=1, max_length=64)], LineTypeCreate]
ConditionSpec = Union[Annotated[int, Field(ge=min(PAPER_CONDITIONS), le=max(PAPER_CONDITIONS))], ConditionCreate]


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


class RunDetail(RunPublic):
    timeline: list[Any]
    has_trace: bool


class SweepCreate(StrictModel):
    model_ids: list[Annotated[str, Field(min_length=1, max_length=64)]] = Field(min_length=1, max_length=20)
    lines: list[LineSpec] = Field(min_length=1, max_length=50)
    conditions: list[ConditionSpec] = Field(min_length=1, max_length=50)
    seeds: list[Annotated[int, Field(ge=0, le=MAX_SEED)]] = Field(min_length=1, max_length=1000)
    name: str | None = Field(None, min_length=1, max_length=128)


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

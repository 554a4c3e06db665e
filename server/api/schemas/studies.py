"""Transfer-study schemas: the request (lines, conditions, seeds, probe protocol) and the study as read back."""

from __future__ import annotations

from dataclasses import fields
from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field, create_model, field_validator

from server.api.schemas.common import SeedField, StrictModel
from server.api.schemas.runs import ConditionSpec, LineSpec, distinct_specs
from server.services.studies import MAX_STUDY_CONDITIONS, MAX_STUDY_SEEDS, MAX_STUDY_TARGETS
from sim.protocol import PROTOCOL_RANGES, ProbeProtocol

_PROTOCOL_DEFAULTS = {f.name: f.default for f in fields(ProbeProtocol)}

_PROTOCOL_FIELDS: dict[str, Any] = {
    name: (float | None, Field(None, ge=low, le=high, description=f"default {_PROTOCOL_DEFAULTS[name]:g}"))
    for name, (low, high) in PROTOCOL_RANGES.items()
}
#: ProbeProtocol overrides: every field optional (the protocol's default), bounded by ``PROTOCOL_RANGES``.
ProtocolCreate: type[StrictModel] = create_model("ProtocolCreate", __base__=StrictModel, **_PROTOCOL_FIELDS)


class StudyCreate(StrictModel):
    source: LineSpec
    targets: list[LineSpec] | None = Field(
        None, min_length=1, max_length=MAX_STUDY_TARGETS, description="default: every built-in line type"
    )
    conditions: list[ConditionSpec] = Field(
        default_factory=lambda: list[ConditionSpec]([1, 2, 3]), min_length=1, max_length=MAX_STUDY_CONDITIONS
    )
    seeds: int = Field(10, ge=1, le=MAX_STUDY_SEEDS, description="insertions per (target, model, condition)")
    probe_seed: int = SeedField
    protocol: ProtocolCreate | None = None  # type: ignore[valid-type]

    @field_validator("targets", "conditions")
    @classmethod
    def _distinct(cls, values: list[Any] | None) -> list[Any] | None:
        """Targets are distinct by name, conditions by value: a repeat would run the same cells twice."""
        return None if values is None else distinct_specs(values)

    def protocol_overrides(self) -> dict[str, float]:
        """The protocol fields the request sets (the rest keep ProbeProtocol's defaults)."""
        return {} if self.protocol is None else self.protocol.model_dump(exclude_none=True)


class StudyPublic(BaseModel):
    id: str = Field(description="the study's id (also its job id: cancel with POST /api/jobs/{id}/cancel)")
    state: str = Field(description="queued | running | succeeded | failed | cancelled")
    progress: float = Field(ge=0.0, le=1.0)
    message: str
    error: str | None
    params: dict[str, Any]
    report: dict[str, Any] | None = Field(description="cells, accuracy and settings once succeeded")
    markdown: str | None = Field(description="the report as a Markdown table once succeeded")
    heatmap_url: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None

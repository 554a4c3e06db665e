"""Job schemas: the durable job row as the API shows it, and the bodies that start jobs."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field, field_validator

from server.api.schemas.common import Id, NewName, SeedField, StrictModel
from server.api.schemas.runs import LineSpec, distinct_specs


class JobPublic(BaseModel):
    id: str
    kind: str
    state: str = Field(description="queued | running | succeeded | failed | cancelled")
    params: dict[str, Any]
    progress: float = Field(ge=0.0, le=1.0)
    message: str
    result: dict[str, Any] | None
    error: str | None
    attempts: int
    cancel_requested: bool
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None


class TrainingJobCreate(StrictModel):
    dataset_ids: list[Id] = Field(min_length=1, max_length=100)
    n_prototypes: int = Field(30, ge=18, le=1000, description="competitive neurons S1")
    learning_rate: float = Field(0.01, gt=0.0, le=1.0)
    epochs: int = Field(100, ge=1, le=2000)
    seed: int = SeedField
    name: NewName | None = None

    @field_validator("dataset_ids")
    @classmethod
    def _distinct(cls, ids: list[str]) -> list[str]:
        """Refused, not dropped, as sweeps refuse repeated values: a repeat is the client's mistake."""
        return distinct_specs(ids)


class GenerationJobCreate(StrictModel):
    source_dataset_id: str = Field(min_length=1, max_length=64)
    target_line: LineSpec
    n_samples: int = Field(5400, ge=18, le=100_000)
    seed: int = SeedField
    calibration_dataset_id: str | None = Field(None, min_length=1, max_length=64)
    name: NewName | None = None

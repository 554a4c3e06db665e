"""Recording, dataset and model schemas."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from pydantic import BaseModel, Field, field_validator
from pydantic_core import PydanticCustomError

from server.api.schemas.common import Id, NewName, ORMModel, SeedField, StrictModel
from server.api.schemas.runs import LineSpec, distinct_specs


class RecordingCreate(StrictModel):
    """Scripted probe takes: one case, a list, or the whole protocol (``cases`` omitted)."""

    line: LineSpec
    cases: list[Annotated[int, Field(ge=1, le=18)]] | None = Field(
        None, min_length=1, max_length=18, description="cases 1..18; all when omitted"
    )
    seed: int = SeedField
    build_dataset: bool | None = Field(None, description="build a dataset at the end (default: whole protocol)")

    @field_validator("cases")
    @classmethod
    def _distinct_cases(cls, cases: list[int] | None) -> list[int] | None:
        if cases is not None and len(set(cases)) != len(cases):
            raise PydanticCustomError("repeated", "repeats a case", {"allowed": "distinct cases 1..18"})
        return cases


class RecordingPublic(ORMModel):
    id: str
    line_name: str
    case: int
    operator: str
    seed: int | None
    status: str = Field(description="recording | complete | incomplete")
    status_reason: str | None
    n_samples: int
    n_flagged: int
    duration_s: float
    group_id: str | None
    job_id: str | None
    created_at: datetime
    completed_at: datetime | None


class RecordingDetail(RecordingPublic):
    line_params: dict[str, Any]
    meta: dict[str, Any]
    has_trace: bool


class SamplesPublic(BaseModel):
    feature_names: list[str]
    X: list[list[float]]
    time_s: list[float]
    label: list[int]
    flagged: list[bool]


class DatasetCreate(StrictModel):
    recording_ids: list[Id] = Field(min_length=1, max_length=1000)
    name: NewName | None = None
    include_flagged: bool = True

    @field_validator("recording_ids")
    @classmethod
    def _distinct(cls, ids: list[str]) -> list[str]:
        """Refused, not dropped, as sweeps refuse repeated values: a repeat is the client's mistake."""
        return distinct_specs(ids)


class UploadCreate(StrictModel):
    """A file pair as written by ``save`` (npz base64-encoded, the JSON manifest as an object)."""

    npz_base64: str = Field(min_length=4)
    manifest: dict[str, Any]
    name: NewName | None = None


class DatasetPublic(ORMModel):
    id: str
    name: str
    origin: str
    line_name: str
    n_samples: int
    n_measured: int
    n_virtual: int
    n_flagged: int
    job_id: str | None
    created_at: datetime


class DatasetDetail(DatasetPublic):
    meta: dict[str, Any]


class ModelPublic(ORMModel):
    id: str
    name: str
    origin: str
    n_prototypes: int
    accuracy: float | None
    dataset_ids: list[str]
    job_id: str | None
    created_at: datetime


class ModelDetail(ModelPublic):
    metrics: dict[str, Any]
    manifest: dict[str, Any]


class ConfusionPublic(BaseModel):
    classes: list[int]
    matrix: list[list[int]] = Field(description="rows = true class, columns = predicted")
    per_class_recall: list[float | None]
    accuracy: float | None


class DatasetDerive(StrictModel):
    """A new dataset from this one: episodes (indices of its 15 Hz export, one per take) and recordings
    dropped, other datasets appended."""

    drop_episodes: list[Annotated[int, Field(ge=0)]] = Field(default_factory=list, max_length=100_000)
    drop_recordings: list[Id] = Field(default_factory=list, max_length=1000)
    merge_with: list[Id] = Field(default_factory=list, max_length=100)
    name: NewName | None = None

    @field_validator("merge_with")
    @classmethod
    def _distinct(cls, ids: list[str]) -> list[str]:
        """A repeat would append the same samples twice (the service also refuses the dataset's own id)."""
        return distinct_specs(ids)

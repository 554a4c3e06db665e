"""What the studio needs of the service layer: :class:`StudioServices`, a typed interface over ``Services``.

Every tab, the probe-take sink and the studio are typed against these protocols, not against
:class:`server.services.Services` itself, so the studio's dependency on the server is exactly the methods
listed here (``Services`` satisfies them structurally; mypy checks that where ``web.cli`` passes one in).
Rows (``ModelRow``, ``DatasetRow``, ``Recording``, ``Run``) and :class:`~server.jobs.JobInfo` are the
service layer's own return types. :data:`STREAM_FIELDS` (name -> trailing shape of the arrays of one live
recording chunk) is the service layer's chunk schema, re-exported here as part of the interface.
"""

from __future__ import annotations

import builtins
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np

from server.db.models import DatasetRow, ModelRow, Recording, Run
from server.jobs import JobInfo
from server.services import Page
from server.services.line_types import LineTypeView
from server.services.recordings import STREAM_FIELDS
from server.workflows.insertion import InsertionResult
from server.workflows.seeds import MAX_SEED
from sim.conditions import InitialCondition
from sim.discrete_event import Decision
from sim.episode import Episode, Observation
from sim.line_type import LineType

__all__ = [
    "MAX_SEED",
    "STREAM_FIELDS",
    "InsertionResult",
    "DatasetsPort",
    "JobsPort",
    "LineTypesPort",
    "ModelsPort",
    "RecordingsPort",
    "RunsPort",
    "JobInfo",
    "StudioServices",
]


class LineTypesPort(Protocol):
    def list(self, *, limit: int = ..., builtin: bool | None = ...) -> Page[LineTypeView]: ...

    def resolve(self, spec: str | Mapping[str, Any]) -> LineType:
        """A built-in or stored line type by name (raises ``server.errors.NotFound``)."""
        ...


class ModelsPort(Protocol):
    def list(self, *, limit: int = ...) -> Page[ModelRow]: ...

    def get(self, model_id: str) -> ModelRow: ...

    def load(self, model_id: str) -> Any:
        """The fitted classifier (anything with ``predict``) stored as ``model_id``."""
        ...


class DatasetsPort(Protocol):
    def list(self, *, limit: int = ...) -> Page[DatasetRow]: ...

    def from_recordings(self, recording_ids: builtins.list[str], *, name: str | None = ...) -> DatasetRow: ...

    def membership_png(self, dataset_id: str, *, label: int = ...) -> bytes: ...


class RecordingsPort(Protocol):
    def list(self, *, limit: int = ..., status: str | None = ...) -> Page[Recording]: ...

    def trace(self, recording_id: str) -> dict[str, np.ndarray]: ...

    def discard(self, recording_id: str) -> None: ...

    def keep(self, recording_id: str, *, replacing: str | None = ...) -> Recording:
        """Count a reviewed take as its case's; ``replacing`` is deleted in the same transaction."""
        ...

    def kept(self, line: str, *, protocol: Mapping[str, Any] | None = ...) -> dict[int, Recording]:
        """The complete takes of ``line``, newest per case (under ``protocol`` when given)."""
        ...

    def start(
        self,
        line: str | Mapping[str, Any],
        case: int,
        *,
        operator: str = ...,
        seed: int | None = ...,
        meta: Mapping[str, Any] | None = ...,
        awaiting_review: bool = ...,
    ) -> Recording: ...

    def append_chunk(self, recording_id: str, arrays: Mapping[str, Any]) -> int:
        """Store one chunk of the 1 kHz stream: exactly the arrays named in :data:`STREAM_FIELDS`."""
        ...

    def finish(
        self,
        recording_id: str,
        *,
        samples: Mapping[str, np.ndarray] | None = ...,
        audit_reasons: builtins.list[str] | None = ...,
    ) -> Recording: ...

    def abort(self, recording_id: str, reason: str = ...) -> Recording: ...


class RunsPort(Protocol):
    def list(self, *, limit: int = ...) -> Page[Run]: ...

    def get(self, run_id: str) -> Run: ...

    def trace(self, run_id: str) -> dict[str, np.ndarray]: ...

    def insert_live(
        self,
        model: Any,
        line: LineType,
        condition: InitialCondition,
        *,
        seed: int,
        episode: Episode,
        on_tick: Callable[[Observation, Decision | None], None],
        stop: Callable[[], bool],
        trace_every: int,
        max_time_s: float | None = ...,
    ) -> InsertionResult:
        """One insertion on the studio's live episode, in the calling (physics) thread; not stored."""
        ...

    def store_live(
        self,
        model_id: str,
        line: str | Mapping[str, Any],
        condition: int | Mapping[str, Any],
        seed: int,
        result: Any,
    ) -> Run: ...


class JobsPort(Protocol):
    def get(self, job_id: str) -> JobInfo: ...


class StudioServices(Protocol):
    """The service layer as the studio uses it (``server.services.Services`` implements it)."""

    @property
    def line_types(self) -> LineTypesPort: ...

    @property
    def models(self) -> ModelsPort: ...

    @property
    def datasets(self) -> DatasetsPort: ...

    @property
    def recordings(self) -> RecordingsPort: ...

    @property
    def runs(self) -> RunsPort: ...

    @property
    def jobs(self) -> JobsPort: ...

    def start_training(
        self,
        dataset_ids: list[str],
        *,
        n_prototypes: int = ...,
        learning_rate: float = ...,
        epochs: int = ...,
        seed: int = ...,
        name: str | None = ...,
    ) -> JobInfo:
        """Queue an LVQ training job (result ``model_id``); ``name`` names the model (default from the datasets)."""
        ...

    def start_generation(
        self, source_dataset_id: str, target_line: Any, *, n_samples: int = ..., seed: int = ...
    ) -> JobInfo:
        """Queue a fuzzy virtual-data generation job (result ``dataset_id``)."""
        ...

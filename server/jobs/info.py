"""Read-only snapshots of job rows, and JSON sanitising of job parameters and results."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np

from server.db.models.job import Job
from server.errors import Invalid
from server.jobs.states import JobState


@dataclass(frozen=True)
class JobInfo:
    """A snapshot of one job row (see :class:`server.db.models.job.Job` for the fields).

    Times are timezone-aware UTC; ``progress`` is the completed fraction 0..1.
    """

    id: str
    kind: str
    state: JobState
    params: dict[str, Any]
    progress: float
    message: str
    result: dict[str, Any] | None
    error: str | None
    lease_owner: str | None
    lease_expires_at: datetime | None
    heartbeat_at: datetime | None
    idempotent: bool
    attempts: int
    max_attempts: int
    cancel_requested: bool
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None

    @classmethod
    def from_row(cls, row: Job) -> JobInfo:
        return cls(
            id=row.id,
            kind=row.kind,
            state=JobState(row.state),
            params=dict(row.params or {}),
            progress=float(row.progress),
            message=row.message or "",
            result=row.result,
            error=row.error,
            lease_owner=row.lease_owner,
            lease_expires_at=row.lease_expires_at,
            heartbeat_at=row.heartbeat_at,
            idempotent=bool(row.idempotent),
            attempts=int(row.attempts),
            max_attempts=int(row.max_attempts),
            cancel_requested=bool(row.cancel_requested),
            created_at=row.created_at,
            started_at=row.started_at,
            finished_at=row.finished_at,
        )

    @property
    def terminal(self) -> bool:
        return self.state.terminal

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form: the state as its string, times as ISO 8601 strings (or None)."""
        out: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, JobState):
                value = value.value
            elif isinstance(value, datetime):
                value = value.isoformat()
            out[name] = value
        return out


def jsonable(value: Any, *, field: str) -> Any:
    """``value`` as plain JSON types: numpy scalars/arrays become Python numbers/lists, NaN/±inf become None.

    Raises :class:`server.errors.Invalid` naming ``field`` for anything that has no JSON form (PostgreSQL
    rejects NaN in JSON, so non-finite floats are mapped rather than passed through).
    """
    if isinstance(value, (np.bool_, np.integer)):
        value = value.item()  # the Python bool / int of the same value
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), field=field)
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise Invalid(f"JSON object keys must be strings, got {key!r}", field=field)
            out[key] = jsonable(item, field=f"{field}.{key}")
        return out
    if isinstance(value, (list, tuple)):
        return [jsonable(item, field=f"{field}[{i}]") for i, item in enumerate(value)]
    raise Invalid(
        f"{type(value).__name__} has no JSON form",
        field=field,
        allowed="dict, list, str, int, float, bool, None, numpy scalars/arrays",
    )


def json_object(value: Mapping[str, Any] | None, *, field: str) -> dict[str, Any]:
    """A JSON object (dict) from ``value`` (None → {}); raises :class:`Invalid` naming ``field`` otherwise."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise Invalid(f"must be a JSON object, got {type(value).__name__}", field=field)
    out: dict[str, Any] = jsonable(value, field=field)
    json.dumps(out, allow_nan=False)
    return out

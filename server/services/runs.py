"""Autonomous insertion runs: queued as jobs (headless) or stored after a live studio run."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from learning.model_file import code_version
from server.db.base import utcnow
from server.db.models import Artifact, Run
from server.errors import Conflict, Invalid
from server.services.common import Page, ServiceContext, check_int, domain_errors, fetch_or_not_found, newest_first_page
from server.services.deletion import delete_atomically, refuse_if_in_use
from server.services.line_types import LineTypeService, refuse_other_parameters_in
from server.services.models import ModelService
from server.workflows.insertion import InsertionResult, run_insertion
from server.workflows.seeds import MAX_SEED
from sim.conditions import PAPER_CONDITIONS, InitialCondition
from sim.discrete_event import Decision
from sim.episode import Episode, Observation
from sim.line_type import LineType


def resolve_condition(spec: int | Mapping[str, Any], *, field: str = "condition") -> InitialCondition:
    """Paper condition 1..3 or a condition object (mm, mm, deg)."""
    if isinstance(spec, int) and not isinstance(spec, bool):
        if spec not in PAPER_CONDITIONS:
            raise Invalid(f"{spec} is not a paper condition", field=field, allowed="1, 2, 3 or a condition object")
        return PAPER_CONDITIONS[spec]
    if isinstance(spec, Mapping):
        with domain_errors(field):
            return InitialCondition.from_dict(spec)
    raise Invalid(f"must be 1..3 or an object, got {type(spec).__name__}", field=field)


def result_fields(record: Mapping[str, Any]) -> dict[str, Any]:
    """Row columns of an insertion record (:meth:`~server.workflows.insertion.InsertionResult.record`)."""
    timeline = list(record["timeline"]) + [dict(d, kind="decision") for d in record.get("decisions", [])]
    return {
        "success": bool(record["success"]),
        "event": str(record["event"]),
        "insertion_time_s": float(record["insertion_time_s"]),
        "final_depth_m": float(record["final_depth_m"]),
        "max_force_N": float(record["max_force_N"]),
        "timeline": _jsonable(timeline),
    }


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


class RunService:
    """Queue, store, list and read insertion runs."""

    def __init__(self, service_context: ServiceContext, line_types: LineTypeService, models: ModelService) -> None:
        self._context = service_context
        self._line_types = line_types
        self._models = models

    def _new_row(
        self, model_id: str, line: str | Mapping[str, Any], condition: int | Mapping[str, Any], seed: int, mode: str
    ) -> Run:
        self._models.get(model_id)
        line_type = self._line_types.resolve(line)
        initial = resolve_condition(condition)
        check_int("seed", seed, 0, MAX_SEED)
        return Run(
            model_id=model_id,
            line_name=line_type.name,
            line_params=line_type.to_dict(),
            condition=initial.to_dict(),
            seed=seed,
            mode=mode,
            code_version=code_version(),
        )

    def _insert(self, row: Run) -> None:
        """Store a new run row; its line name must not stand for other parameters (checked in the insert)."""
        with self._context.db.write() as session:
            refuse_other_parameters_in(session, [LineType.from_dict(row.line_params)], field="line.name")
            session.add(row)
            session.flush()

    def start(
        self, model_id: str, line: str | Mapping[str, Any], condition: int | Mapping[str, Any], *, seed: int = 0
    ) -> tuple[Run, Any]:
        """Queue a headless run; returns ``(run row, JobInfo)``."""
        row = self._new_row(model_id, line, condition, seed, "headless")
        self._insert(row)
        job = self._context.jobs.submit("run", {"run_id": row.id})
        with self._context.db.write() as session:
            stored = session.get_one(Run, row.id)
            stored.job_id = job.id
            return stored, job

    def store_result(self, run_id: str, record: Mapping[str, Any]) -> Run:
        """Write a finished run's outcome and trace (``record``: the insertion runner's result dict)."""
        with self._context.db.write() as session:
            row = fetch_or_not_found(session, Run, run_id, "run", field="run_id")
            trace = {k: np.asarray(v) for k, v in (record.get("trace") or {}).items()}
            if trace:
                row.trace_artifact_id = self._context.store.put_arrays(session, "trace", trace).id
            for key, value in result_fields(record).items():
                setattr(row, key, value)
            row.status = "succeeded"
            row.finished_at = utcnow()
            return row

    def mark(self, run_id: str, status: str, error: str | None = None) -> None:
        with self._context.db.write() as session:
            row = session.get(Run, run_id)
            if row is not None:
                row.status = status
                row.error = error[:1000] if error else None
                if status in ("succeeded", "failed"):
                    row.finished_at = utcnow()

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
        max_time_s: float | None = None,
    ) -> InsertionResult:
        """Run one insertion on the caller's live ``episode`` (the studio's cell); nothing is stored.

        ``on_tick``, ``stop``, ``trace_every`` and ``max_time_s`` (s, None: the line's budget) are those of
        :func:`server.workflows.insertion.run_insertion`; :meth:`store_live` stores the result.
        """
        return run_insertion(
            model,
            line,
            condition,
            seed=seed,
            on_tick=on_tick,
            stop=stop,
            episode=episode,
            trace_every=trace_every,
            max_time_s=max_time_s,
        )

    def store_live(
        self, model_id: str, line: str | Mapping[str, Any], condition: int | Mapping[str, Any], seed: int, result: Any
    ) -> Run:
        """Store a run the studio executed live (``result`` is an InsertionResult)."""
        row = self._new_row(model_id, line, condition, seed, "live")
        row.status = "running"
        self._insert(row)
        return self.store_result(row.id, result.record(seed=seed, with_trace=True))

    def list(
        self,
        *,
        limit: int = 50,
        offset: int = 0,
        model_id: str | None = None,
        line: str | None = None,
        sweep_id: str | None = None,
    ) -> Page[Run]:
        where = [
            clause
            for value, clause in (
                (model_id, Run.model_id == model_id),
                (line, Run.line_name == line),
                (sweep_id, Run.sweep_id == sweep_id),
            )
            if value is not None
        ]
        return newest_first_page(self._context.db, Run, limit=limit, offset=offset, where=where)

    def get(self, run_id: str) -> Run:
        with self._context.db.read() as session:
            row = fetch_or_not_found(session, Run, run_id, "run", field="run_id")
            return row

    def trace_artifact(self, run_id: str) -> Artifact:
        row = self.get(run_id)
        if row.trace_artifact_id is None:
            raise Conflict(f"run {run_id} has no trace ({row.status})", field="run_id", allowed="finished runs")
        with self._context.db.read() as session:
            return session.get_one(Artifact, row.trace_artifact_id)

    def trace(self, run_id: str) -> dict[str, np.ndarray]:
        """The run's trace arrays (time_s, tip_pos_m, insertion_depth_m, wrench, ...) for replay."""
        return self._context.store.load_arrays(self.trace_artifact(run_id))

    def delete(self, run_id: str) -> None:
        """Delete the run's row and trace file together; :class:`Conflict` while it is queued or running."""

        def remove(session: Session) -> list[str | None]:
            row = fetch_or_not_found(session, Run, run_id, "run", field="run_id")
            if row.status in ("queued", "running"):
                raise Conflict(f"run {run_id} is {row.status}", field="run_id", allowed="finished runs")
            refuse_if_in_use(session, run_id, field="run_id")
            artifact = row.trace_artifact_id
            session.delete(row)
            return [artifact]

        delete_atomically(self._context, remove)

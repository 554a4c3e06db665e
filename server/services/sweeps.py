"""Sweeps: models × lines × conditions × seeds fanned out as insertion tasks (the job in ``sweep_job``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from server.db.base import utcnow
from server.db.models import Sweep
from server.errors import Invalid, NotFound
from server.services.common import Page, ServiceContext, check_ids, check_int, fetch_or_not_found, newest_first_page
from server.services.line_types import LineTypeService, refuse_other_parameters_in
from server.services.models import ModelService
from server.services.runs import resolve_condition
from server.workflows.seeds import MAX_SEED
from server.workflows.sweep_spec import SweepSpec


class SweepService:
    """Start, list and read sweeps."""

    def __init__(self, service_context: ServiceContext, line_types: LineTypeService, models: ModelService) -> None:
        self._context = service_context
        self._line_types = line_types
        self._models = models

    def start(
        self,
        *,
        model_ids: Sequence[str],
        lines: Sequence[str | Mapping[str, Any]],
        conditions: Sequence[int | Mapping[str, Any]],
        seeds: Sequence[int],
        name: str | None = None,
    ) -> tuple[Sweep, Any]:
        """Queue a sweep; returns ``(sweep row, JobInfo)``."""
        ids = check_ids("model_ids", model_ids, max_items=20)
        for model_id in ids:
            try:
                self._models.get(model_id)
            except NotFound:
                raise NotFound(f"no model {model_id!r}", field="model_ids") from None
        if not lines or len(lines) > 50:
            raise Invalid(f"{len(lines)} lines given", field="lines", allowed="1..50 line types")
        line_types = [self._line_types.resolve(line, field=f"lines[{i}]") for i, line in enumerate(lines)]
        line_dicts = [line_type.to_dict() for line_type in line_types]
        if not conditions or len(conditions) > 50:
            raise Invalid(f"{len(conditions)} conditions given", field="conditions", allowed="1..50 conditions")
        condition_dicts = [resolve_condition(c, field=f"conditions[{i}]").to_dict() for i, c in enumerate(conditions)]
        if not seeds or len(seeds) > 1000:
            raise Invalid(f"{len(seeds)} seeds given", field="seeds", allowed="1..1000 seeds")
        seed_list = list(dict.fromkeys(check_int(f"seeds[{i}]", s, 0, MAX_SEED) for i, s in enumerate(seeds)))
        spec = SweepSpec(
            model_ids=tuple(ids), lines=tuple(line_dicts), conditions=tuple(condition_dicts), seeds=tuple(seed_list)
        )
        label = name or f"sweep {len(ids)}×{len(line_dicts)}×{len(condition_dicts)}×{len(seed_list)}"
        if not isinstance(label, str) or len(label) > 128 or not label.strip():
            raise Invalid("must be 1..128 characters", field="name", allowed="1..128 characters")
        with self._context.db.write() as session:
            row = Sweep(name=label, spec=spec.grid_params(), status="queued", n_tasks=spec.n_runs)
            session.add(row)
            session.flush()
        job = self._context.jobs.submit(
            "sweep",
            dict(spec.grid_params(), sweep_id=row.id),
            check=lambda session: refuse_other_parameters_in(session, line_types, field="lines"),
        )
        with self._context.db.write() as session:
            stored = session.get_one(Sweep, row.id)
            stored.job_id = job.id
            return stored, job

    def finish(self, sweep_id: str, *, status: str, result: Mapping[str, Any] | None = None) -> None:
        """Record the end of a sweep job (called by the job wrapper)."""
        with self._context.db.write() as session:
            row = session.get(Sweep, sweep_id)
            if row is None:
                return
            row.status = status
            if result is not None:
                row.summary = list(result.get("table", []))
                row.n_done = int(result.get("n_runs", row.n_done))
            row.finished_at = None if status == "queued" else utcnow()

    def set_running(self, sweep_id: str) -> None:
        with self._context.db.write() as session:
            row = session.get(Sweep, sweep_id)
            if row is not None:
                row.status = "running"

    def list(self, *, limit: int = 50, offset: int = 0) -> Page[Sweep]:
        return newest_first_page(self._context.db, Sweep, limit=limit, offset=offset)

    def get(self, sweep_id: str) -> Sweep:
        with self._context.db.read() as session:
            return fetch_or_not_found(session, Sweep, sweep_id, "sweep", field="sweep_id")

    def done_count(self, sweep: Sweep) -> int:
        """Runs with a stored result: the final count, or the task results written so far while running."""
        if sweep.status in ("queued", "running") and sweep.job_id:
            return len(self._context.jobs.task_results(sweep.job_id))
        return sweep.n_done

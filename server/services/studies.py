"""Studies: the line-kind transfer study as a durable job (the job function is in ``study_job``).

A study is its job: the study id is the job id, the report is the job's result, and the heat map and the
resumable cache live in ``<data_dir>/studies/<study id>/``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from server.errors import Conflict, Invalid, NotFound
from server.jobs import JobInfo, JobState
from server.services.common import ServiceContext, check_int, check_page, domain_errors
from server.services.line_types import LineTypeService
from server.services.preflight import check_study_protocol
from server.services.runs import resolve_condition
from server.workflows.seeds import MAX_SEED
from server.workflows.study import check_study_grid
from sim.catalog import builtin_lines
from sim.conditions import PAPER_CONDITIONS
from sim.protocol import ProbeProtocol

#: Job kind of a study.
STUDY_KIND = "study"
#: Insertions per (target, model, condition) cell a REST study may ask for.
MAX_STUDY_SEEDS = 100
#: Most target lines and conditions of one study.
MAX_STUDY_TARGETS = 50
MAX_STUDY_CONDITIONS = 10


class StudyService:
    """Start, list and read transfer studies."""

    def __init__(self, service_context: ServiceContext, line_types: LineTypeService) -> None:
        self._context = service_context
        self._line_types = line_types

    def study_dir(self, study_id: str) -> Path:
        """The folder of study ``study_id``: ``cache/``, ``study.json``, ``study.md``, ``study.png``."""
        return Path(self._context.settings.data_dir) / "studies" / study_id

    def start(
        self,
        source: str | Mapping[str, Any],
        *,
        targets: Sequence[str | Mapping[str, Any]] | None = None,
        conditions: Sequence[int | Mapping[str, Any]] | None = None,
        seeds: int = 10,
        probe_seed: int = 0,
        protocol: Mapping[str, Any] | None = None,
    ) -> JobInfo:
        """Queue a study (arguments as :meth:`job_params`); returns its JobInfo (the study id is its id)."""
        params = self.job_params(
            source, targets=targets, conditions=conditions, seeds=seeds, probe_seed=probe_seed, protocol=protocol
        )
        job: JobInfo = self._context.jobs.submit(STUDY_KIND, params)
        return job

    def job_params(
        self,
        source: str | Mapping[str, Any],
        *,
        targets: Sequence[str | Mapping[str, Any]] | None = None,
        conditions: Sequence[int | Mapping[str, Any]] | None = None,
        seeds: int = 10,
        probe_seed: int = 0,
        protocol: Mapping[str, Any] | None = None,
    ) -> dict[str, Any]:
        """The study job's parameters for ``source`` against ``targets`` (default: every built-in line type).

        ``conditions`` are paper conditions 1..3 or condition objects (default 1, 2, 3); ``seeds`` insertions
        per cell (1..100); ``protocol`` overrides ProbeProtocol fields. Raises :class:`Invalid` naming the
        field: repeated target names, a value out of range, or more than the study's insertion limit.
        """
        source_line = self._line_types.resolve(source, field="source")
        specs: Sequence[Any] = list(builtin_lines().values()) if targets is None else targets
        if not isinstance(specs, Sequence) or not 1 <= len(specs) <= MAX_STUDY_TARGETS:
            raise Invalid("wrong number of targets", field="targets", allowed=f"1..{MAX_STUDY_TARGETS} line types")
        target_lines = [
            spec if targets is None else self._line_types.resolve(spec, field=f"targets[{i}]")
            for i, spec in enumerate(specs)
        ]
        condition_specs: Sequence[Any] = sorted(PAPER_CONDITIONS) if conditions is None else conditions
        if not isinstance(condition_specs, Sequence) or not 1 <= len(condition_specs) <= MAX_STUDY_CONDITIONS:
            raise Invalid(
                "wrong number of conditions", field="conditions", allowed=f"1..{MAX_STUDY_CONDITIONS} conditions"
            )
        resolved = [resolve_condition(c, field=f"conditions[{i}]") for i, c in enumerate(condition_specs)]
        names = [str(c) if isinstance(c, int) else f"custom{i + 1}" for i, c in enumerate(condition_specs)]
        if len(set(names)) != len(names):
            raise Invalid(f"repeats a condition: {names}", field="conditions", allowed="distinct conditions")
        check_int("seeds", seeds, 1, MAX_STUDY_SEEDS)
        check_int("probe_seed", probe_seed, 0, MAX_SEED)
        with domain_errors("protocol"):
            probe_protocol = ProbeProtocol.from_dict(dict(protocol or {}))
        check_study_protocol(probe_protocol)  # the job generates from its probe: enough samples per class
        with domain_errors():
            check_study_grid(seeds, target_lines, resolved)
        return {
            "source": source_line.to_dict(),
            "targets": [t.to_dict() for t in target_lines],
            "conditions": [c.to_dict() for c in resolved],
            "condition_names": names,
            "seeds": seeds,
            "probe_seed": probe_seed,
            "protocol": probe_protocol.to_dict(),
        }

    def get(self, study_id: str) -> JobInfo:
        """The study's job, or :class:`NotFound` naming ``study_id`` (also for a job of another kind)."""
        try:
            job: JobInfo = self._context.jobs.get(study_id)
        except NotFound:
            raise NotFound(f"no study {study_id!r}", field="study_id") from None
        if job.kind != STUDY_KIND:
            raise NotFound(f"no study {study_id!r}", field="study_id")
        return job

    def list(self, *, limit: int = 50, offset: int = 0) -> tuple[list[JobInfo], int]:
        """One page of studies, newest first, and how many there are."""
        check_page(limit, offset)
        jobs = self._context.jobs
        return jobs.list(kind=STUDY_KIND, limit=limit, offset=offset), jobs.count(kind=STUDY_KIND)

    def heatmap_png(self, study_id: str) -> bytes:
        """The finished study's heat map (PNG bytes); :class:`Conflict` while it is not finished."""
        job = self.get(study_id)
        if job.state != JobState.SUCCEEDED:
            raise Conflict(f"study {study_id} is {job.state.value}", field="study_id", allowed="a succeeded study")
        path = self.study_dir(study_id) / "study.png"
        if not path.is_file():
            raise NotFound(f"study {study_id} has no heat map", field="study_id")
        return path.read_bytes()

"""The REST study job: :func:`server.workflows.study.run_study` with its fan-out on the job's task executor.

The study writes its probes and finished cells to a cache folder that belongs to the job (``study_dir(job
id)``), so a job the reconciler requeues after a crash resumes without redoing them. Probe recordings are not
JSON, so the fan-out goes straight to the executor, not through ``job_context.map_tasks`` (which persists every
task result); the cache is the durable record instead.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from server.jobs.context import JobContext
from server.jobs.executors import TasksCancelled
from server.workflows.study import run_study
from sim.conditions import InitialCondition
from sim.line_type import LineType
from sim.protocol import ProbeProtocol

StudyDir = Callable[[str], Path]
#: Share of the progress bar given to probing; insertions fill the rest (probes are 18 long tasks per line).
PROBE_SHARE = 0.3


def make_study_job(study_dir: StudyDir) -> Callable[..., dict[str, Any]]:
    """The job function of kind ``"study"`` (register it idempotent: a lost study resumes from its cache).

    Args:
        study_dir: ``job id -> folder`` holding the study's ``cache/``, ``study.json``, ``study.md`` and
            ``study.png``.

    Job parameters: ``source`` (LineType dict), ``targets`` (LineType dicts), ``conditions`` (condition
    dicts), ``condition_names`` (one each), ``seeds`` (insertions per cell), ``probe_seed``, ``protocol``
    (ProbeProtocol dict). Result: ``{"report": StudyReport.to_dict() without figure paths, "markdown": str}``.
    """

    def study(
        job_context: JobContext,
        *,
        source: dict[str, Any],
        targets: list[dict[str, Any]],
        conditions: list[dict[str, Any]],
        condition_names: list[str],
        seeds: int,
        probe_seed: int,
        protocol: dict[str, Any],
    ) -> dict[str, Any]:
        calls = itertools.count(1)

        def map_tasks(fn: Callable[..., Any], tasks: Mapping[str, Mapping[str, Any]]) -> Iterator[tuple[str, Any]]:
            # Keys unique per attempt and per fan-out: a retried job never collides with its old futures.
            prefix = f"liveline-{job_context.job_id}-a{job_context.attempt}-{next(calls)}"
            try:
                yield from job_context.executor.map(
                    fn, tasks, key_prefix=prefix, cancelled=lambda: job_context.cancelled
                )
            except TasksCancelled:
                job_context.check_cancelled()
                raise

        def on_progress(stage: str, done: int, total: int) -> None:
            share = done / max(total, 1)
            fraction = PROBE_SHARE * share if stage == "probe" else PROBE_SHARE + (1.0 - PROBE_SHARE) * share
            job_context.progress(min(fraction, 1.0), f"{stage} {done}/{total}", force=done == total)

        job_context.progress(0.0, "starting the study", force=True)
        report = run_study(
            LineType.from_dict(source),
            [LineType.from_dict(t) for t in targets],
            out_dir=study_dir(job_context.job_id),
            seeds=seeds,
            conditions=[InitialCondition.from_dict(c) for c in conditions],
            condition_names=condition_names,
            probe_seed=probe_seed,
            protocol=ProbeProtocol.from_dict(protocol),
            map_tasks=map_tasks,
            on_progress=on_progress,
        )
        job_context.check_cancelled()
        body = report.to_dict()
        body.pop("figures", None)  # server paths; the heat map has its own route
        return {"report": body, "markdown": report.markdown()}

    return study

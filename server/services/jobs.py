"""The job kinds of the service layer: the functions the job manager runs, and their registration.

Each function is ``fn(job_context, **params) -> dict``; it loads inputs through the services, hands the heavy call
to the task executor (``job_context.run_task``: a Dask worker process by default, so the API keeps its GIL) and
stores the outcome through the services. Cancellation is checked between steps. One factory per kind builds its
function over the services it needs; :func:`register_jobs` registers them all.
"""

from __future__ import annotations

import concurrent.futures as cf
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from sqlalchemy import select

from learning.model_file import code_version
from server.db.models import Run
from server.jobs import JobCancelled, ServerShutdown
from server.services import tasks
from server.services.study_job import make_study_job
from server.services.sweep_job import make_sweep_job
from server.workflows.insertion import insertion_task
from server.workflows.sweep_spec import SweepRun

if TYPE_CHECKING:
    from server.db.session import Database
    from server.jobs import JobContext, JobManager
    from server.services.datasets import DatasetService
    from server.services.models import ModelService
    from server.services.recordings import RecordingService
    from server.services.runs import RunService
    from server.services.studies import StudyService
    from server.services.sweeps import SweepService

JobFunction = Callable[..., dict[str, Any]]

#: Probe cases of one recording job recorded at once (the default LocalCluster has two workers). A small
#: thread pool, not ``map_tasks``: each take brackets its task with database writes (open, store the trace),
#: and ``map_tasks`` would persist every 1 kHz trace as a task result.
RECORDING_PARALLELISM = 2
#: Job kinds and whether re-running from scratch is safe (the reconciler requeues idempotent ones). A study
#: resumes from its cache folder, so a re-run redoes no finished probe or cell.
JOB_KINDS = {
    "training": False,
    "generation": False,
    "recording": False,
    "run": False,
    "sweep": True,
    "study": True,
}


def training_job(dataset_service: DatasetService, model_service: ModelService) -> JobFunction:
    """Kind ``"training"``: an LVQ fit on stored datasets; result ``{"model_id", "accuracy"}``."""

    def training(
        job_context: JobContext,
        *,
        dataset_ids: list[str],
        n_prototypes: int,
        learning_rate: float,
        epochs: int,
        seed: int,
        name: str | None = None,
    ) -> dict[str, Any]:
        job_context.progress(0.05, "loading datasets", force=True)
        datasets = dataset_service.load_many(dataset_ids)
        job_context.check_cancelled()
        job_context.progress(0.1, f"training on {sum(len(d) for d in datasets)} samples", force=True)
        model, metrics = job_context.run_task(
            tasks.train_task,
            datasets=datasets,
            n_prototypes=n_prototypes,
            learning_rate=learning_rate,
            epochs=epochs,
            seed=seed,
        )
        job_context.check_cancelled()
        provenance = {
            "dataset_ids": dataset_ids,
            "n_prototypes": n_prototypes,
            "learning_rate": learning_rate,
            "epochs": epochs,
            "seed": seed,
            "job_id": job_context.job_id,
            "lines": sorted({name for d in datasets for name in d.line.tolist()}),
            "code_version": code_version(),
        }
        row = model_service.store(
            model,
            name=name or f"lvq {'+'.join(dataset_ids)}"[:128],
            origin="training",
            metrics=metrics,
            provenance=provenance,
            dataset_ids=dataset_ids,
            job_id=job_context.job_id,
        )
        return {"model_id": row.id, "accuracy": row.accuracy}

    return training


def generation_job(dataset_service: DatasetService) -> JobFunction:
    """Kind ``"generation"``: fuzzy virtual data for a target line; result ``{"dataset_id", "n_samples"}``."""

    def generation(
        job_context: JobContext,
        *,
        source_dataset_id: str,
        target_line: dict[str, Any],
        n_samples: int,
        seed: int,
        calibration_dataset_id: str | None = None,
        name: str | None = None,
    ) -> dict[str, Any]:
        job_context.progress(0.05, "loading the source dataset", force=True)
        source = dataset_service.load(source_dataset_id)
        calibration = dataset_service.load(calibration_dataset_id) if calibration_dataset_id else None
        job_context.check_cancelled()
        dataset = job_context.run_task(
            tasks.generate_task,
            source=source,
            target=target_line,
            n_samples=n_samples,
            seed=seed,
            calibration=calibration,
        )
        job_context.check_cancelled()
        row = dataset_service.store(
            dataset,
            origin="generation",
            job_id=job_context.job_id,
            name=name or f"virtual {target_line['name']} from {source_dataset_id}",
            field="n_samples",
        )
        return {"dataset_id": row.id, "n_samples": row.n_samples}

    return generation


def recording_job(dataset_service: DatasetService, recording_service: RecordingService) -> JobFunction:
    """Kind ``"recording"``: scripted probe takes; result ``{"recording_ids"}`` (+ ``"dataset_id"``)."""

    def recording(
        job_context: JobContext,
        *,
        line: dict[str, Any],
        cases: list[int],
        seed: int,
        group_id: str | None = None,
        build_dataset: bool = False,
    ) -> dict[str, Any]:
        done: list[int] = []
        lock = threading.Lock()

        def take(case: int) -> str:
            job_context.check_cancelled()
            row = recording_service.start(
                line, case, operator="scripted", seed=seed, job_id=job_context.job_id, group_id=group_id
            )
            try:
                recorded = job_context.run_task(tasks.record_case_task, line=line, case=case, seed=seed)
                recording_service.complete(
                    row.id,
                    recorded.trace,
                    case=case,
                    audit_reasons=list(recorded.reasons),
                    samples={"X": recorded.X, "time_s": recorded.time_s, "flagged": recorded.flagged},
                )
            except BaseException as exc:
                # Nothing of a scripted take is stored before it completes: no empty 'incomplete' rows.
                recording_service.end_failed(row.id, f"{type(exc).__name__}: {exc}")
                raise
            with lock:
                done.append(case)
                job_context.progress(len(done) / len(cases), f"{len(done)}/{len(cases)} cases recorded", force=True)
            return row.id

        job_context.progress(0.0, f"recording {len(cases)} cases", force=True)
        # Cases are independent: keep both executor workers busy; ids come back in case order.
        with cf.ThreadPoolExecutor(RECORDING_PARALLELISM, thread_name_prefix="liveline-take") as pool:
            futures = [pool.submit(take, case) for case in cases]
            try:
                recording_ids = [future.result() for future in futures]
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
        result: dict[str, Any] = {"recording_ids": recording_ids}
        if build_dataset:
            result["dataset_id"] = dataset_service.from_recordings(recording_ids).id
        return result

    return recording


def run_job(model_service: ModelService, run_service: RunService) -> JobFunction:
    """Kind ``"run"``: one headless insertion stored on its run row; result ``{"run_id", "success", "event"}``."""

    def run(job_context: JobContext, *, run_id: str) -> dict[str, Any]:
        row = run_service.get(run_id)
        run_service.mark(run_id, "running")
        try:
            npz, manifest = model_service.files(row.model_id)
            result = job_context.run_task(
                insertion_task,
                model_npz=npz,
                model_manifest=manifest,
                line=row.line_params,
                condition=row.condition,
                seed=row.seed,
                trace_every=1,
            )
        except BaseException as exc:
            run_service.mark(run_id, "failed", f"{type(exc).__name__}: {exc}")
            raise
        stored = run_service.store_result(run_id, result)
        return {"run_id": run_id, "success": stored.success, "event": stored.event}

    return run


def end_status(exc: BaseException) -> str:
    """The row status of a job that raised ``exc``: a shutdown requeues an idempotent job ("queued")."""
    if isinstance(exc, ServerShutdown):
        return "queued"
    return "cancelled" if isinstance(exc, JobCancelled) else "failed"


def sweep_job(db: Database, model_service: ModelService, sweep_service: SweepService) -> JobFunction:
    """Kind ``"sweep"``: a grid of insertions, each stored as a ``runs`` row; result ``{"n_runs", "table"}``."""

    def store_sweep_run(job_context: JobContext, sweep_run: SweepRun, summary: dict[str, Any]) -> None:
        key = f"{job_context.job_id}/{sweep_run.task_id}"[:200]
        with db.write() as session:
            if session.scalar(select(Run.id).where(Run.task_key == key)) is not None:
                return
            session.add(
                Run(
                    model_id=sweep_run.model_id,
                    line_name=sweep_run.line["name"],
                    line_params=sweep_run.line,
                    condition=sweep_run.condition,
                    seed=sweep_run.seed,
                    mode="headless",
                    status="failed" if summary.get("error") else "succeeded",
                    error=summary.get("error"),
                    success=bool(summary.get("success")),
                    event=summary.get("event"),
                    insertion_time_s=summary.get("insertion_time_s"),
                    final_depth_m=summary.get("final_depth_m"),
                    max_force_N=summary.get("max_force_N"),
                    timeline=summary.get("timeline") or [],
                    sweep_id=job_context.params.get("sweep_id"),
                    task_key=key,
                    job_id=job_context.job_id,
                    code_version=code_version(),
                )
            )

    inner_sweep = make_sweep_job(model_service.files, on_result=store_sweep_run)

    def sweep(job_context: JobContext, *, sweep_id: str, **params: Any) -> dict[str, Any]:
        sweep_service.set_running(sweep_id)
        try:
            result = inner_sweep(job_context, **params)
        except BaseException as exc:
            sweep_service.finish(sweep_id, status=end_status(exc))
            raise
        sweep_service.finish(sweep_id, status="succeeded", result=result)
        return result

    return sweep


def register_jobs(
    job_manager: JobManager,
    *,
    db: Database,
    dataset_service: DatasetService,
    model_service: ModelService,
    recording_service: RecordingService,
    run_service: RunService,
    sweep_service: SweepService,
    study_service: StudyService,
) -> None:
    """Register every job kind on ``job_manager`` (before it starts), working through the given services."""
    functions = {
        "training": training_job(dataset_service, model_service),
        "generation": generation_job(dataset_service),
        "recording": recording_job(dataset_service, recording_service),
        "run": run_job(model_service, run_service),
        "sweep": sweep_job(db, model_service, sweep_service),
        "study": make_study_job(study_service.study_dir),
    }
    for kind, idempotent in JOB_KINDS.items():
        job_manager.register(kind, functions[kind], idempotent=idempotent)

"""``/api/jobs`` (status, progress, cancel) and the job-starting resources ``/api/training-jobs`` and
``/api/generation-jobs``."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Query

from server.api.deps import PagingDep, ServicesDep
from server.api.schemas.common import PagePublic
from server.api.schemas.jobs import GenerationJobCreate, JobPublic, TrainingJobCreate
from server.api.schemas.runs import spec_value

router = APIRouter(tags=["jobs"])
JobIdPath = Annotated[str, Path(min_length=1, max_length=64)]
STATES = "queued|running|succeeded|failed|cancelled"


def job_public(info: Any) -> JobPublic:
    return JobPublic.model_validate(info.to_dict())


@router.get("/jobs", response_model=PagePublic[JobPublic])
def list_jobs(
    services: ServicesDep,
    paging: PagingDep,
    kind: Annotated[str | None, Query(max_length=64)] = None,
    state: Annotated[str | None, Query(pattern=f"^({STATES})$")] = None,
) -> PagePublic[JobPublic]:
    items = services.jobs.list(kind=kind, state=state, limit=paging.limit, offset=paging.offset)
    total = services.jobs.count(kind=kind, state=state)
    return PagePublic(items=[job_public(j) for j in items], total=total, limit=paging.limit, offset=paging.offset)


@router.get("/jobs/{job_id}", response_model=JobPublic)
def get_job(job_id: JobIdPath, services: ServicesDep) -> JobPublic:
    return job_public(services.jobs.get(job_id))


@router.post("/jobs/{job_id}/cancel", response_model=JobPublic)
def cancel_job(job_id: JobIdPath, services: ServicesDep) -> JobPublic:
    """Queued jobs are cancelled at once; running ones at their next checkpoint; finished ones give 409."""
    return job_public(services.jobs.cancel(job_id))


@router.post("/training-jobs", response_model=JobPublic, status_code=202, tags=["models"])
def start_training(body: TrainingJobCreate, services: ServicesDep) -> JobPublic:
    """Train an LVQ model on datasets; the job's result holds ``model_id``."""
    return job_public(
        services.start_training(
            body.dataset_ids,
            n_prototypes=body.n_prototypes,
            learning_rate=body.learning_rate,
            epochs=body.epochs,
            seed=body.seed,
            name=body.name,
        )
    )


@router.post("/generation-jobs", response_model=JobPublic, status_code=202, tags=["datasets"])
def start_generation(body: GenerationJobCreate, services: ServicesDep) -> JobPublic:
    """Fuzzy virtual data for a target line type; the job's result holds ``dataset_id``."""
    return job_public(
        services.start_generation(
            body.source_dataset_id,
            spec_value(body.target_line),
            n_samples=body.n_samples,
            seed=body.seed,
            calibration_dataset_id=body.calibration_dataset_id,
            name=body.name,
        )
    )

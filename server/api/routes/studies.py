"""``/api/studies``: the line-kind transfer study as a job (its report and heat map when it succeeds)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Response

from server.api.deps import PagingDep, ServicesDep
from server.api.schemas.common import PagePublic
from server.api.schemas.runs import spec_value
from server.api.schemas.studies import StudyCreate, StudyPublic

router = APIRouter(tags=["studies"])
IdPath = Annotated[str, Path(min_length=1, max_length=64)]
PNG_RESPONSE: dict[int | str, dict[str, Any]] = {
    200: {"content": {"image/png": {}}, "description": "the success heat map"}
}


def study_public(job: Any) -> StudyPublic:
    result = job.result or {}
    done = job.state.value == "succeeded"
    return StudyPublic(
        id=job.id,
        state=job.state.value,
        progress=job.progress,
        message=job.message,
        error=job.error,
        params=job.params,
        report=result.get("report") if done else None,
        markdown=result.get("markdown") if done else None,
        heatmap_url=f"/api/studies/{job.id}/heatmap.png" if done else None,
        created_at=job.created_at,
        started_at=job.started_at,
        finished_at=job.finished_at,
    )


@router.post("/studies", response_model=StudyPublic, status_code=202)
def start_study(body: StudyCreate, services: ServicesDep) -> StudyPublic:
    """Queue a transfer study; poll ``GET /api/studies/{id}`` for progress and, when done, the report."""
    job = services.studies.start(
        spec_value(body.source),
        targets=None if body.targets is None else [spec_value(t) for t in body.targets],
        conditions=[spec_value(c) for c in body.conditions],
        seeds=body.seeds,
        probe_seed=body.probe_seed,
        protocol=body.protocol_overrides(),
    )
    return study_public(job)


@router.get("/studies", response_model=PagePublic[StudyPublic])
def list_studies(services: ServicesDep, paging: PagingDep) -> PagePublic[StudyPublic]:
    items, total = services.studies.list(limit=paging.limit, offset=paging.offset)
    return PagePublic(items=[study_public(j) for j in items], total=total, limit=paging.limit, offset=paging.offset)


@router.get("/studies/{study_id}", response_model=StudyPublic)
def get_study(study_id: IdPath, services: ServicesDep) -> StudyPublic:
    return study_public(services.studies.get(study_id))


@router.get("/studies/{study_id}/heatmap.png", response_class=Response, responses=PNG_RESPONSE)
def study_heatmap(study_id: IdPath, services: ServicesDep) -> Response:
    """Success per target, model and condition (409 until the study has succeeded)."""
    return Response(content=services.studies.heatmap_png(study_id), media_type="image/png")

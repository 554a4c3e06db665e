"""``/api/probe-jobs`` queues the scripted operator's takes (a case, a list or the whole protocol);
``/api/recordings`` lists them, shows detail, samples and the trace, and discards takes no job uses.

``POST /api/recordings`` is the former name of ``POST /api/probe-jobs`` (deprecated, same behaviour)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Response

from learning.features import FEATURE_NAMES
from server.api.deps import PagingDep, ServicesDep
from server.api.routes.files import BINARY_RESPONSE, download
from server.api.routes.jobs import job_public
from server.api.schemas.common import PagePublic
from server.api.schemas.data import RecordingCreate, RecordingDetail, RecordingPublic, SamplesPublic
from server.api.schemas.jobs import JobPublic
from server.api.schemas.runs import spec_value
from server.errors import Conflict, NotFound
from server.services import Services

router = APIRouter(prefix="/recordings", tags=["recordings"])
probe_router = APIRouter(prefix="/probe-jobs", tags=["recordings"])
IdPath = Annotated[str, Path(min_length=1, max_length=64)]


def _job_active(services: Services, job_id: str) -> bool:
    try:
        return not services.jobs.get(job_id).terminal
    except NotFound:  # the job row was purged: nothing uses the recording any more
        return False


@probe_router.post("", response_model=JobPublic, status_code=202)
def start_probe_job(body: RecordingCreate, services: ServicesDep) -> JobPublic:
    """Queue the scripted operator's takes; the job's result lists ``recording_ids`` (and ``dataset_id``
    for a whole protocol)."""
    return job_public(
        services.start_recording(
            spec_value(body.line), cases=body.cases, seed=body.seed, build_dataset=body.build_dataset
        )
    )


@router.post("", response_model=JobPublic, status_code=202, deprecated=True)
def start_recording(body: RecordingCreate, services: ServicesDep) -> JobPublic:
    """Former name of ``POST /api/probe-jobs`` (kept for existing clients)."""
    return start_probe_job(body, services)


@router.get("", response_model=PagePublic[RecordingPublic])
def list_recordings(
    services: ServicesDep,
    paging: PagingDep,
    line: Annotated[str | None, Query(max_length=64)] = None,
    status: Annotated[str | None, Query(pattern="^(recording|complete|incomplete)$")] = None,
    case: Annotated[int | None, Query(ge=1, le=18)] = None,
    group_id: Annotated[str | None, Query(max_length=64)] = None,
) -> PagePublic[RecordingPublic]:
    page = services.recordings.list(
        limit=paging.limit, offset=paging.offset, line=line, status=status, case=case, group_id=group_id
    )
    return PagePublic(
        items=[RecordingPublic.model_validate(r) for r in page.items],
        total=page.total,
        limit=page.limit,
        offset=page.offset,
    )


@router.get("/{recording_id}", response_model=RecordingDetail)
def get_recording(recording_id: IdPath, services: ServicesDep) -> RecordingDetail:
    row = services.recordings.get(recording_id)
    return RecordingDetail(
        **RecordingPublic.model_validate(row).model_dump(),
        line_params=row.line_params,
        meta=row.meta,
        has_trace=row.trace_artifact_id is not None,
    )


@router.get("/{recording_id}/samples", response_model=SamplesPublic)
def get_samples(recording_id: IdPath, services: ServicesDep) -> SamplesPublic:
    """The 15 Hz feature samples (N, N·m) with labels and audit flags."""
    samples = services.recordings.samples(recording_id)
    return SamplesPublic(
        feature_names=list(FEATURE_NAMES),
        X=samples["X"].tolist(),
        time_s=samples["time_s"].tolist(),
        label=samples["label"].tolist(),
        flagged=samples["flagged"].tolist(),
    )


@router.get("/{recording_id}/trace", response_class=Response, responses=BINARY_RESPONSE)
def download_trace(recording_id: IdPath, services: ServicesDep) -> Response:
    """The 1 kHz trace as an npz (arrays only; load with ``allow_pickle=False``)."""
    artifact = services.recordings.trace_artifact(recording_id)
    return download(
        services.store.read_bytes(artifact), filename=f"{recording_id}-trace.npz", media_type="application/octet-stream"
    )


@router.delete("/{recording_id}", status_code=204, response_class=Response)
def discard_recording(recording_id: IdPath, services: ServicesDep) -> Response:
    """Delete a take and its files; 409 while the job that records it (or builds a dataset from it) runs."""
    row = services.recordings.get(recording_id)
    if row.job_id is not None and _job_active(services, row.job_id):
        raise Conflict(
            f"job {row.job_id} is still using this recording",
            field="recording_id",
            allowed="recordings whose job has finished (cancel the job first)",
        )
    services.recordings.discard(recording_id)
    return Response(status_code=204)

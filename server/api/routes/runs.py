"""``/api/runs`` (autonomous insertions) and ``/api/sweeps`` (grids of runs → success table)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from fastapi import APIRouter, Path, Query, Response

from server.api.deps import PagingDep, ServicesDep
from server.api.routes.files import BINARY_RESPONSE, download
from server.api.schemas.common import PagePublic
from server.api.schemas.runs import RunCreate, RunDetail, RunPublic, SweepCreate, SweepPublic, spec_value

if TYPE_CHECKING:
    from server.db.models.run import Run

router = APIRouter(tags=["runs"])
IdPath = Annotated[str, Path(min_length=1, max_length=64)]


def _detail(row: Run) -> RunDetail:
    return RunDetail(
        **RunPublic.model_validate(row).model_dump(), timeline=row.timeline, has_trace=row.trace_artifact_id is not None
    )


@router.post("/runs", response_model=RunDetail, status_code=202)
def start_run(body: RunCreate, services: ServicesDep) -> RunDetail:
    """Queue a headless insertion; poll ``GET /api/runs/{id}`` (or its ``job_id``) for the outcome."""
    row, _job = services.runs.start(body.model_id, spec_value(body.line), spec_value(body.condition), seed=body.seed)
    return _detail(row)


@router.get("/runs", response_model=PagePublic[RunPublic])
def list_runs(
    services: ServicesDep,
    paging: PagingDep,
    model_id: Annotated[str | None, Query(max_length=64)] = None,
    line: Annotated[str | None, Query(max_length=64)] = None,
    sweep_id: Annotated[str | None, Query(max_length=64)] = None,
) -> PagePublic[RunPublic]:
    page = services.runs.list(limit=paging.limit, offset=paging.offset, model_id=model_id, line=line, sweep_id=sweep_id)
    return PagePublic(
        items=[RunPublic.model_validate(r) for r in page.items], total=page.total, limit=page.limit, offset=page.offset
    )


@router.get("/runs/{run_id}", response_model=RunDetail)
def get_run(run_id: IdPath, services: ServicesDep) -> RunDetail:
    return _detail(services.runs.get(run_id))


@router.get("/runs/{run_id}/trace", response_class=Response, responses=BINARY_RESPONSE)
def download_run_trace(run_id: IdPath, services: ServicesDep) -> Response:
    artifact = services.runs.trace_artifact(run_id)
    return download(
        services.store.read_bytes(artifact), filename=f"{run_id}-trace.npz", media_type="application/octet-stream"
    )


@router.delete("/runs/{run_id}", status_code=204, response_class=Response)
def delete_run(run_id: IdPath, services: ServicesDep) -> Response:
    """Delete a finished run and its trace (409 while it is queued or running)."""
    services.runs.delete(run_id)
    return Response(status_code=204)


@router.post("/sweeps", response_model=SweepPublic, status_code=202, tags=["sweeps"])
def start_sweep(body: SweepCreate, services: ServicesDep) -> SweepPublic:
    """Models × lines × conditions × seeds; the summary table fills in when the sweep job finishes."""
    row, _job = services.sweeps.start(
        model_ids=body.model_ids,
        lines=[spec_value(v) for v in body.lines],
        conditions=[spec_value(v) for v in body.conditions],
        seeds=body.seeds,
        name=body.name,
    )
    return SweepPublic.model_validate(row)


@router.get("/sweeps", response_model=PagePublic[SweepPublic], tags=["sweeps"])
def list_sweeps(services: ServicesDep, paging: PagingDep) -> PagePublic[SweepPublic]:
    page = services.sweeps.list(limit=paging.limit, offset=paging.offset)
    return PagePublic(
        items=[SweepPublic.model_validate(r) for r in page.items],
        total=page.total,
        limit=page.limit,
        offset=page.offset,
    )


@router.get("/sweeps/{sweep_id}", response_model=SweepPublic, tags=["sweeps"])
def get_sweep(sweep_id: IdPath, services: ServicesDep) -> SweepPublic:
    row = services.sweeps.get(sweep_id)
    return SweepPublic.model_validate(row).model_copy(update={"n_done": services.sweeps.done_count(row)})

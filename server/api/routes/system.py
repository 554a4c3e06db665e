"""``/api/health``, ``/api/version`` and what a client can discover: the built-in conditions and the 18
probe cases."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy import text

from learning.model_file import code_version
from server.api.deps import ServicesDep
from sim.conditions import CONDITION_LIMITS, PAPER_CONDITIONS
from sim.contact_state import N_CLASSES
from sim.protocol import ProbeProtocol

router = APIRouter(tags=["system"])


class HealthPublic(BaseModel):
    """``status`` is ``ok`` only when every part can do its work; each part says ``ok`` or why not."""

    status: str = Field(description="ok | degraded")
    database: str = Field(description="dialect (sqlite | postgresql)")
    database_writable: str = Field(description="ok, or why writes would fail")
    storage_writable: str = Field(description="ok, or why the artifact store cannot be written")
    executor: str = Field(description="threads | dask: not started | dask: <n> workers | dask: <problem>")
    jobs_running: int


class VersionPublic(BaseModel):
    name: str
    version: str
    api: str


class ConditionPublic(BaseModel):
    number: int
    meaning: str
    x_offset_mm: float = Field(description="line tip from the sleeve axis, +x right, mm")
    z_offset_mm: float = Field(description="line tip from the sleeve axis, +z up, mm")
    sleeve_roll_deg: float = Field(description="sleeve roll about x, right-handed, degrees")


class ConditionsPublic(BaseModel):
    items: list[ConditionPublic]
    limits: dict[str, float] = Field(description="largest magnitude of each field of a condition object")


class ProbeCasePublic(BaseModel):
    number: int = Field(description="case 1..18 = the class label of its samples")
    dx: int = Field(description="push of the line centre in x: -1, 0, +1")
    dz: int = Field(description="push of the line centre in z: -1, 0, +1")
    dphi: int = Field(description="sign of the sleeve roll: +1, -1")
    sleeve_roll_deg: float
    push_mm: list[float] = Field(description="nominal push (x, z), mm")
    text: str


_CONDITION_MEANING = {
    1: "lateral offset of the line tip (paper condition 1)",
    2: "sleeve rolled about the insertion axis (paper condition 2)",
    3: "lateral and vertical offset with a sleeve roll (paper condition 3)",
}


def _executor_state(services: Any) -> str:
    executor = services.jobs.executor
    if type(executor).__name__ != "DaskExecutor":
        return "threads"
    if not executor.started:
        return "dask: not started (starts with the first job)"
    try:
        return f"dask: {len(executor.client.scheduler_info().get('workers', {}))} workers"
    except Exception as exc:  # a broken client is reported, not raised
        return f"dask: {type(exc).__name__}"


@router.get("/health", response_model=HealthPublic, responses={503: {"model": HealthPublic}})
def health(services: ServicesDep) -> Any:
    """Whether the server can do its work: database reachable and writable, artifact store writable, the
    job executor. 200 when everything is ``ok``, 503 with the same body when something is not."""
    try:
        with services.db.read() as session:
            session.execute(text("SELECT 1"))
        database_writable = services.db.write_problem() or "ok"
    except Exception as exc:  # health reports, it never fails
        database_writable = f"the database cannot be reached ({type(exc).__name__})"
    body = HealthPublic(
        status="ok",
        database=services.db.engine.dialect.name,
        database_writable=database_writable,
        storage_writable=services.store.write_problem() or "ok",
        executor=_executor_state(services),
        jobs_running=services.jobs.count(state="running") if database_writable == "ok" else 0,
    )
    if body.database_writable != "ok" or body.storage_writable != "ok":
        body.status = "degraded"
        return JSONResponse(body.model_dump(), status_code=503)
    return body


@router.get("/version", response_model=VersionPublic)
def version() -> VersionPublic:
    return VersionPublic(name="liveline-studio", version=code_version(), api="1")


@router.get("/conditions", response_model=ConditionsPublic)
def conditions() -> ConditionsPublic:
    """The built-in initial conditions (``"condition": 1..3``); any other is a JSON object within ``limits``."""
    return ConditionsPublic(
        items=[
            ConditionPublic(number=n, meaning=_CONDITION_MEANING[n], **c.to_dict())
            for n, c in sorted(PAPER_CONDITIONS.items())
        ],
        limits=dict(CONDITION_LIMITS),
    )


@router.get("/probe-cases", response_model=list[ProbeCasePublic])
def probe_cases() -> list[ProbeCasePublic]:
    """The 18 cases of the scripted probe (what ``POST /api/probe-jobs`` records, in this order)."""
    protocol = ProbeProtocol()
    return [
        ProbeCasePublic(**{**c.to_dict(), "push_mm": list(c.push_mm)})
        for c in (protocol.case(label) for label in range(1, N_CLASSES + 1))
    ]

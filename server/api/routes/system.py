"""``/api/health`` and ``/api/version``."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel
from sqlalchemy import text

from learning.model_file import code_version
from server.api.deps import ServicesDep

router = APIRouter(tags=["system"])


class HealthPublic(BaseModel):
    status: str
    database: str
    jobs_running: int


class VersionPublic(BaseModel):
    name: str
    version: str
    api: str


@router.get("/health", response_model=HealthPublic)
def health(services: ServicesDep) -> HealthPublic:
    """Liveness plus a database round trip."""
    with services.db.read() as session:
        session.execute(text("SELECT 1"))
    return HealthPublic(
        status="ok", database=services.db.engine.dialect.name, jobs_running=services.jobs.count(state="running")
    )


@router.get("/version", response_model=VersionPublic)
def version() -> VersionPublic:
    return VersionPublic(name="liveline-studio", version=code_version(), api="1")

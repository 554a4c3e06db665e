"""``/api/line-types``: built-ins read-only, custom CRUD validated by ``sim.line_type.LineType``."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Response

from server.api.deps import PagingDep, ServicesDep
from server.api.schemas.common import PagePublic
from server.api.schemas.line_types import LineTypeCreate, LineTypePublic, LineTypeUpdate
from server.services.line_types import LineTypeView

router = APIRouter(prefix="/line-types", tags=["line-types"])
NamePath = Annotated[str, Path(min_length=1, max_length=64)]


def _public(view: LineTypeView) -> LineTypePublic:
    return LineTypePublic(builtin=view.builtin, **view.line.to_dict())


@router.get("", response_model=PagePublic[LineTypePublic])
def list_line_types(
    services: ServicesDep, paging: PagingDep, builtin: Annotated[bool | None, Query()] = None
) -> PagePublic[LineTypePublic]:
    page = services.line_types.list(limit=paging.limit, offset=paging.offset, builtin=builtin)
    return PagePublic(items=[_public(v) for v in page.items], total=page.total, limit=page.limit, offset=page.offset)


@router.get("/{name}", response_model=LineTypePublic)
def get_line_type(name: NamePath, services: ServicesDep) -> LineTypePublic:
    return _public(services.line_types.get(name))


@router.post("", response_model=LineTypePublic, status_code=201)
def create_line_type(body: LineTypeCreate, services: ServicesDep) -> LineTypePublic:
    return _public(services.line_types.create(body.model_dump()))


@router.patch("/{name}", response_model=LineTypePublic)
def update_line_type(name: NamePath, body: LineTypeUpdate, services: ServicesDep) -> LineTypePublic:
    return _public(services.line_types.update(name, body.model_dump(exclude_unset=True, exclude_none=True)))


@router.delete("/{name}", status_code=204, response_class=Response)
def delete_line_type(name: NamePath, services: ServicesDep) -> Response:
    services.line_types.delete(name)
    return Response(status_code=204)

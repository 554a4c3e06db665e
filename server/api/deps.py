"""FastAPI dependencies, all as ``Annotated`` aliases: the services, paging and the bearer-token guard."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, Query, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.errors import ServerError
from server.services import Services
from server.services.common import MAX_PAGE_SIZE

_bearer = HTTPBearer(auto_error=False, description="required on mutating requests when LIVELINE_API_TOKEN is set")
_SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


class Unauthorized(ServerError):
    """Missing or wrong bearer token on a mutating request (HTTP 401)."""


def get_services(request: Request) -> Services:
    """The app's :class:`Services` (tests override this dependency or pass their own instance)."""
    return request.app.state.services


ServicesDep = Annotated[Services, Depends(get_services)]


def require_token(
    request: Request,
    services: ServicesDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """Mutating requests need ``Authorization: Bearer <LIVELINE_API_TOKEN>`` when a token is configured."""
    token = services.settings.api_token
    if not token or request.method in _SAFE_METHODS:
        return
    if credentials is None or not secrets.compare_digest(credentials.credentials.encode(), token.encode()):
        raise Unauthorized(
            "a valid bearer token is required for this request",
            field="Authorization",
            allowed="Bearer <LIVELINE_API_TOKEN>",
        )


class Paging:
    """``limit`` (1..500, default 50) and ``offset`` (>= 0) query parameters."""

    def __init__(
        self,
        limit: Annotated[int, Query(ge=1, le=MAX_PAGE_SIZE)] = 50,
        offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    ) -> None:
        self.limit = limit
        self.offset = offset


PagingDep = Annotated[Paging, Depends()]

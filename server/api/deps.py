"""FastAPI dependencies, all as ``Annotated`` aliases: the services, paging, and the guards every API
request passes in this order: the bearer token (401), no unknown query parameters (422), and, for
mutating requests, storage and database that can be written (503).

The token is enforced first by :class:`~server.api.token_gate.TokenGateMiddleware`, before the body is
read; :func:`require_token` repeats the check (and declares the bearer scheme in the OpenAPI document)
for an app assembled without that middleware."""

from __future__ import annotations

import secrets
from typing import Annotated, Any

from fastapi import Depends, Query, Request
from fastapi.dependencies.models import Dependant
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.errors import Invalid, ServerError
from server.services import Services
from server.services.common import MAX_PAGE_SIZE
from server.storage import StorageUnavailable

_bearer = HTTPBearer(auto_error=False, description="required on mutating requests when LIVELINE_API_TOKEN is set")
_SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


class Unauthorized(ServerError):
    """Missing or wrong bearer token on a mutating request (HTTP 401)."""


def get_services(request: Request) -> Services:
    """The app's :class:`Services` (tests override this dependency or pass their own instance)."""
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]


def token_accepted(request: Request) -> bool:
    """True when ``request`` needs no token (safe method, no token configured) or carries the right one.

    Read from the raw header so the check can run before the body is parsed (a malformed body without
    a token is a 401, not a 422).
    """
    token = request.app.state.services.settings.api_token
    if not token or request.method in _SAFE_METHODS:
        return True
    scheme, _, credentials = request.headers.get("authorization", "").partition(" ")
    return scheme.lower() == "bearer" and secrets.compare_digest(credentials.strip().encode(), token.encode())


def unauthorized() -> Unauthorized:
    return Unauthorized(
        "a valid bearer token is required for this request",
        field="Authorization",
        allowed="Bearer <LIVELINE_API_TOKEN>",
    )


def require_token(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """Mutating requests need ``Authorization: Bearer <LIVELINE_API_TOKEN>`` when a token is configured."""
    if not token_accepted(request):
        raise unauthorized()


def _query_names(dependant: Dependant) -> set[str]:
    names = {param.alias for param in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


def reject_unknown_query(request: Request) -> None:
    """Refuse query parameters the route does not declare (``?line_name=B`` must not list everything)."""
    route: Any = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None:
        return
    known = _query_names(dependant)
    unknown = sorted(set(request.query_params) - known)
    if unknown:
        raise Invalid(
            f"unknown query parameter {unknown[0]!r}",
            field=f"query.{unknown[0]}",
            allowed=", ".join(sorted(known)) or "no query parameters",
        )


def require_writable(request: Request, services: ServicesDep) -> None:
    """Mutating requests need a writable artifact store and database (503 otherwise, nothing attempted)."""
    if request.method in _SAFE_METHODS:
        return
    problem = services.store.write_problem() or services.db.write_problem()
    if problem is not None:
        raise StorageUnavailable(problem, field="storage", allowed="a writable data directory and database")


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

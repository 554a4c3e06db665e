"""Translate errors to JSON 4xx bodies (:class:`~server.api.schemas.common.ErrorPublic`).

Service errors keep their ``field`` and ``allowed``; request-validation errors name the first bad field
(``body.n_prototypes``, ``query.limit``) and its allowed range from pydantic's constraint context.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from learning.errors import LearningError
from server.api.deps import Unauthorized
from server.api.schemas.common import ErrorPublic
from server.errors import Conflict, Invalid, NotFound, ServerError
from sim.errors import SimError

_STATUS = {
    NotFound: (404, "not_found"),
    Conflict: (409, "conflict"),
    Invalid: (422, "invalid"),
    Unauthorized: (401, "unauthorized"),
}
_CONSTRAINTS = (
    ("ge", ">= {}"),
    ("gt", "> {}"),
    ("le", "<= {}"),
    ("lt", "< {}"),
    ("min_length", "length >= {}"),
    ("max_length", "length <= {}"),
    ("expected", "{}"),
    ("pattern", "matching {}"),
)

#: Documented error responses of every route.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorPublic, "description": text}
    for code, text in (
        (400, "malformed request body"),
        (401, "missing or wrong bearer token"),
        (404, "unknown id"),
        (409, "conflicts with stored state"),
        (413, "request body too large"),
        (422, "invalid parameters (names the field and the range)"),
    )
}


def error_body(
    error: str,
    message: str,
    *,
    field: str | None = None,
    allowed: str | None = None,
    errors: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    return ErrorPublic(error=error, message=message, field=field, allowed=allowed, errors=errors or []).model_dump()


def _allowed(constraints: dict[str, Any] | None) -> str | None:
    if not constraints:
        return None
    parts = [fmt.format(constraints[key]) for key, fmt in _CONSTRAINTS if key in constraints]
    return ", ".join(parts) or None


def _jsonable_detail(detail: dict[str, Any]) -> dict[str, Any]:
    return {
        "loc": [str(p) for p in detail.get("loc", ())],
        "msg": str(detail.get("msg", "")),
        "type": str(detail.get("type", "")),
        "allowed": _allowed(detail.get("ctx")),
    }


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ServerError)
    async def _server_error(request: Request, exc: ServerError) -> JSONResponse:
        status, kind = next(
            ((code, kind) for cls, (code, kind) in _STATUS.items() if isinstance(exc, cls)), (400, "bad_request")
        )
        headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
        return JSONResponse(
            error_body(kind, exc.message, field=exc.field, allowed=exc.allowed), status_code=status, headers=headers
        )

    @app.exception_handler(SimError)
    @app.exception_handler(LearningError)
    async def _domain_error(request: Request, exc: Exception) -> JSONResponse:
        return JSONResponse(
            error_body("invalid", str(exc), field=getattr(exc, "field", None), allowed=getattr(exc, "allowed", None)),
            status_code=422,
        )

    @app.exception_handler(RequestValidationError)
    async def _validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
        details = [_jsonable_detail(d) for d in exc.errors()]
        first = details[0] if details else {"loc": [], "msg": "invalid request", "allowed": None}
        field = ".".join(p for p in first["loc"] if p not in ("function-after", "function-before"))
        return JSONResponse(
            error_body("invalid", first["msg"], field=field or None, allowed=first["allowed"], errors=details),
            status_code=422,
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        kind = {404: "not_found", 405: "method_not_allowed", 413: "too_large"}.get(exc.status_code, "bad_request")
        return JSONResponse(
            error_body(kind, str(exc.detail)), status_code=exc.status_code, headers=getattr(exc, "headers", None)
        )

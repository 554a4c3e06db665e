"""Translate errors to JSON bodies (:class:`~server.api.schemas.common.ErrorPublic`), never bare text.

Service errors keep their ``field`` and ``allowed``; request-validation errors name the first bad field
(``body.n_prototypes``, ``query.limit``) and its allowed range from pydantic's constraint context. For a
union field (a built-in name or number, or a JSON object) the reported error is the one of the branch the
client meant: an error about a value wins over "wrong type for the other branch", and the branch's tag
never appears in ``field``. Storage that cannot be written answers 503; anything unexpected 500, both
in the same JSON shape. A mutating request with a wrong token is a 401 even when its body is malformed.
A body that is not JSON at all is a 400 (``bad_request``, field ``body``), not a 422 whose field would be
the parser's byte offset; NaN or an infinite number is reported as not finite, not as out of range.
"""

from __future__ import annotations

import errno
import json
import logging
import re
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from learning.errors import LearningError
from server.api.deps import Unauthorized, token_accepted, unauthorized
from server.api.schemas.common import ErrorPublic
from server.errors import Conflict, Invalid, NotFound, ServerError
from server.storage import StorageUnavailable
from sim.errors import SimError

_log = logging.getLogger(__name__)

_STATUS = {
    NotFound: (404, "not_found"),
    Conflict: (409, "conflict"),
    Invalid: (422, "invalid"),
    Unauthorized: (401, "unauthorized"),
    StorageUnavailable: (503, "unavailable"),
}
#: Errno values that mean "the data directory cannot take writes" rather than a bug.
_STORAGE_ERRNOS = frozenset({errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT})
#: Location segments pydantic adds for union branches and validator wrappers (not field names).
_TAG = re.compile(r"^(constrained-\w+|function-(after|before|wrap|plain)\[.*\]|int|str|float|bool|[A-Z]\w*)$")
_CONSTRAINTS = (
    ("ge", ">= {}"),
    ("gt", "> {}"),
    ("le", "<= {}"),
    ("lt", "< {}"),
    ("min_length", "length >= {}"),
    ("max_length", "length <= {}"),
    ("expected", "{}"),
    ("pattern", "matching {}"),
    ("allowed", "{}"),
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
        (503, "storage or database cannot be written now"),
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


async def send_error(
    send: Any,
    status: int,
    body: dict[str, Any],
    *,
    headers: tuple[tuple[bytes, bytes], ...] = (),
    close: bool = True,
) -> None:
    """Answer an ASGI request with ``status`` and the JSON :func:`error_body` ``body`` from a middleware.

    ``close``: the request body was left unread, so ``Connection: close`` (draining it to reuse the
    connection would read what the middleware refused to read)."""
    payload = json.dumps(body).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(payload)).encode()),
                *headers,
                *([(b"connection", b"close")] if close else []),
            ],
        }
    )
    await send({"type": "http.response.body", "body": payload})


#: ``allowed`` of errors whose pydantic context names no constraint.
_ALLOWED_BY_TYPE = {
    "finite_number": "a finite number",
    "float_type": "a number",
    "int_type": "an integer",
    "bool_type": "true or false",
    "string_type": "a string",
}


def _allowed(constraints: dict[str, Any] | None, kind: str = "") -> str | None:
    if not constraints:
        return _ALLOWED_BY_TYPE.get(kind)
    parts = [fmt.format(constraints[key]) for key, fmt in _CONSTRAINTS if key in constraints]
    return ", ".join(parts) or None


def _jsonable_detail(detail: dict[str, Any]) -> dict[str, Any]:
    loc = [str(p) for p in detail.get("loc", ())]
    constraints = detail.get("ctx") or {}
    where = constraints.get("where") if detail.get("type") == "text" else None
    field = ".".join([p for p in loc if not _TAG.match(p)] + ([str(where)] if where else []))
    return {
        "loc": loc,
        "field": field,
        "msg": str(detail.get("msg", "")),
        "type": str(detail.get("type", "")),
        "allowed": _allowed(constraints, str(detail.get("type", ""))),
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
        if not token_accepted(request):
            return await _server_error(request, unauthorized())
        return validation_response(list(exc.errors()))

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        kind = {404: "not_found", 405: "method_not_allowed", 413: "too_large"}.get(exc.status_code, "bad_request")
        return JSONResponse(
            error_body(kind, str(exc.detail)), status_code=exc.status_code, headers=getattr(exc, "headers", None)
        )

    @app.exception_handler(OSError)
    async def _os_error(request: Request, exc: OSError) -> JSONResponse:
        if exc.errno in _STORAGE_ERRNOS:
            return await _server_error(
                request,
                StorageUnavailable(
                    f"the data directory cannot be written ({exc.strerror})",
                    field="storage",
                    allowed="a writable data directory",
                ),
            )
        return _unexpected(request, exc)

    @app.exception_handler(OperationalError)
    async def _database_error(request: Request, exc: OperationalError) -> JSONResponse:
        if "readonly" in str(exc.orig).replace("-", "").lower():  # SQLite "readonly", PostgreSQL "read-only"
            return await _server_error(
                request,
                StorageUnavailable("the database cannot be written", field="database", allowed="a writable database"),
            )
        return _unexpected(request, exc)

    @app.exception_handler(Exception)
    async def _any_error(request: Request, exc: Exception) -> JSONResponse:
        return _unexpected(request, exc)


def validation_response(raw: list[Any]) -> JSONResponse:
    """The answer to pydantic/FastAPI errors ``raw``: 400 for a body that is not JSON, else a 422 naming
    the field the client meant (:func:`_meant`) with every problem in ``errors``."""
    malformed = next((d for d in raw if d.get("type") == "json_invalid"), None)
    if malformed is not None:
        return JSONResponse(_malformed_body(malformed), status_code=400)
    details = [_jsonable_detail(d) for d in raw]
    if not details:
        return JSONResponse(error_body("invalid", "invalid request"), status_code=422)
    first = details[_meant(raw)]
    return JSONResponse(
        error_body("invalid", first["msg"], field=first["field"] or None, allowed=first["allowed"], errors=details),
        status_code=422,
    )


def _malformed_body(detail: dict[str, Any]) -> dict[str, Any]:
    """The 400 body for JSON that does not parse: the parser's reason and the byte where it stopped."""
    loc = list(detail.get("loc", ()))
    at = f" at byte {loc[-1]}" if loc and isinstance(loc[-1], int) else ""
    reason = str((detail.get("ctx") or {}).get("error", "JSON decode error"))
    return error_body(
        "bad_request", f"the body is not valid JSON: {reason}{at}", field="body", allowed="a JSON document"
    )


def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    """A bug or an outage we do not classify: logged with its traceback, answered without internals."""
    _log.error("unexpected error on %s %s", request.method, request.url.path, exc_info=exc)
    return JSONResponse(error_body("internal", "internal server error (logged on the server)"), status_code=500)


def _meant(errors: list[Any]) -> int:
    """Index of the error to report: the first that is not a "wrong type for this branch" error of a
    union whose other branch has a real complaint (so ``{"x_offset_mm": 6.1}`` reports the bound). When
    every error is a branch's type error, the deepest one: the client chose the branch whose shape
    matched (``{"x_offset_mm": false}`` is about ``x_offset_mm``, not about not being an integer)."""
    deepest, depth = 0, -1
    for i, error in enumerate(errors):
        loc = [str(p) for p in error.get("loc", ())]
        is_branch_type_error = any(_TAG.match(p) for p in loc) and str(error.get("type", "")).endswith(
            ("_type", "_parsing")
        )
        if not is_branch_type_error:
            return i
        if len(loc) > depth:
            deepest, depth = i, len(loc)
    return deepest

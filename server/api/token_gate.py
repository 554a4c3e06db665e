"""The bearer-token check as a pure ASGI middleware, so it runs before anything reads the body.

A dependency (:func:`~server.api.deps.require_token`) runs only after FastAPI has read and parsed the
JSON body: a 30 MB body cost a second of CPU before its 401, and a body nested a million levels deep
answered 400, not 401. :class:`TokenGateMiddleware` sits in front of the router and answers a mutating
``/api`` request that lacks the token with the same 401 body the dependency gives, without calling
``receive`` once. Safe methods and requests that carry the token pass untouched; the studio's cookie
flow is the studio's own server and is not affected.
"""

from __future__ import annotations

from typing import Any

from starlette.requests import Request

from server.api.deps import token_accepted, unauthorized
from server.api.errors import error_body, send_error

#: Paths the token guards (the landing page and /docs are read-only).
API_PREFIX = "/api"


def _guarded(path: str) -> bool:
    return path == API_PREFIX or path.startswith(API_PREFIX + "/")


class TokenGateMiddleware:
    """Answer 401 (``WWW-Authenticate: Bearer``) for a mutating ``/api`` request without the configured
    token, before its body is read; any other request goes on to ``app`` unchanged."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http" or not _guarded(scope.get("path", "")) or token_accepted(Request(scope)):
            await self.app(scope, receive, send)
            return
        refusal = unauthorized()
        body = error_body("unauthorized", refusal.message, field=refusal.field, allowed=refusal.allowed)
        await send_error(send, 401, body, headers=((b"www-authenticate", b"Bearer"),))

"""``HEAD`` and ``OPTIONS`` wherever ``GET`` works, as a pure ASGI middleware.

FastAPI registers only the methods a route declares, so ``HEAD /api/line-types`` was a 405 although
docs/SECURITY.md lists ``GET``/``HEAD`` as open reads. :class:`SafeMethodsMiddleware`:

- runs a ``HEAD`` request as the ``GET`` of the same URL and sends its status and headers
  (``Content-Length`` included) with an empty body, as RFC 9110 §9.3.2 asks;
- answers ``OPTIONS`` on a known path with 204 and ``Allow`` (a CORS preflight, when CORS is on, is
  answered by the CORS middleware outside this one); an unknown path stays a 404;
- adds ``HEAD, OPTIONS`` to the ``Allow`` header of a 405 for a path that has ``GET``.
"""

from __future__ import annotations

from typing import Any

from starlette.routing import Match


def _declared_methods(routes: list[Any], scope: dict[str, Any]) -> set[str]:
    methods: set[str] = set()
    for route in routes:
        # FastAPI >= 0.16x keeps an included router as one lazy route whose candidates are the real ones.
        candidates = getattr(route, "effective_candidates", None)
        if callable(candidates):
            methods |= _declared_methods(candidates(), scope)
            continue
        declared = getattr(route, "methods", None)
        if declared and route.matches(scope)[0] != Match.NONE:
            methods |= set(declared)
    return methods


def allowed_methods(app: Any, scope: dict[str, Any]) -> list[str]:
    """The methods the routes of ``app`` answer on ``scope``'s path (``HEAD``/``OPTIONS`` added when any
    route matches), sorted; empty when no route has this path."""
    methods = _declared_methods(list(getattr(getattr(app, "router", None), "routes", [])), scope)
    if methods:
        methods |= {"OPTIONS"} | ({"HEAD"} if "GET" in methods else set())
    return sorted(methods)


class SafeMethodsMiddleware:
    """``HEAD`` as a body-less ``GET``, ``OPTIONS`` as 204 + ``Allow``, and a full ``Allow`` on a 405."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        method = scope.get("method")
        if method == "OPTIONS":
            methods = allowed_methods(scope.get("app"), scope)
            if methods:
                allow = ", ".join(methods).encode()
                await send({"type": "http.response.start", "status": 204, "headers": [(b"allow", allow)]})
                await send({"type": "http.response.body", "body": b""})
                return
        inner = dict(scope, method="GET") if method == "HEAD" else scope

        async def reply(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start" and message.get("status") == 405:
                message = dict(message, headers=self._full_allow(scope, message.get("headers", [])))
            elif message["type"] == "http.response.body" and method == "HEAD":
                message = {"type": "http.response.body", "body": b"", "more_body": message.get("more_body", False)}
            await send(message)

        await self.app(inner, receive, reply)

    @staticmethod
    def _full_allow(scope: dict[str, Any], headers: list[tuple[bytes, bytes]]) -> list[tuple[bytes, bytes]]:
        methods = allowed_methods(scope.get("app"), scope)
        if not methods:
            return list(headers)
        return [(k, v) for k, v in headers if k.lower() != b"allow"] + [(b"allow", ", ".join(methods).encode())]

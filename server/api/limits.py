"""Request-body limits as pure ASGI middlewares: the size (Content-Length and the streamed bytes) and text
no UTF-8 store can hold (lone surrogates in a JSON body)."""

from __future__ import annotations

import json
from typing import Any

from server.api.errors import error_body, send_error


class BodyLimitMiddleware:
    """Answer 413 for bodies larger than ``max_bytes`` before the route reads them into memory."""

    def __init__(self, app: Any, *, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def _reject(self, send: Any) -> None:
        body = error_body(
            "too_large", "the request body is too large", field="body", allowed=f"<= {self.max_bytes} bytes"
        )
        await send_error(send, 413, body)

    def _declared_too_big(self, scope: dict[str, Any]) -> bool:
        """True when a Content-Length header is over the limit or not a number."""
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    too_big = int(value) > self.max_bytes
                except ValueError:
                    too_big = True
                if too_big:
                    return True
        return False

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        if self._declared_too_big(scope):
            await self._reject(send)
            return
        seen = 0
        exceeded = False
        replaced = False

        async def limited_receive() -> dict[str, Any]:
            nonlocal seen, exceeded
            message: dict[str, Any] = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    exceeded = True
                    raise _TooLarge
            return message

        async def guarded_send(message: dict[str, Any]) -> None:
            # The framework may turn the receive error into its own 400; answer 413 instead.
            nonlocal replaced
            if exceeded:
                if not replaced and message["type"] == "http.response.start":
                    replaced = True
                    await self._reject(send)
                return
            await send(message)

        try:
            await self.app(scope, limited_receive, guarded_send)
        except _TooLarge:
            if not replaced:
                await self._reject(send)


class _TooLarge(Exception):
    """A streamed body passed the limit."""


class JsonTextMiddleware:
    """Answer 422 for a JSON body holding a lone surrogate (``"\\ud800"``) anywhere, keys included.

    Such text parses as JSON but no UTF-8 file, database driver or response can hold it, and the
    validation error that would name it cannot be rendered either; so it is refused here, before any
    route runs, naming the path (``body.manifest.meta.note``). Requests without a valid token pass
    through untouched so the token check still answers first (401). The body is already bounded by
    :class:`BodyLimitMiddleware`, which wraps this one.
    """

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http" or scope.get("method") in ("GET", "HEAD", "OPTIONS") or not _is_json(scope):
            await self.app(scope, receive, send)
            return
        from starlette.requests import Request

        from server.api.deps import token_accepted

        if not token_accepted(Request(scope)):
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        while True:
            message = await receive()
            if message["type"] != "http.request":
                await self.app(scope, _replay([], message), send)
                return
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        where = _lone_surrogate_path(body)
        if where is not None:
            body_error = error_body(
                "invalid", f"{where}: holds a lone surrogate", field=where, allowed="valid Unicode text"
            )
            await send_error(send, 422, body_error, close=False)
            return
        await self.app(scope, _replay([body], None), send)


def _is_json(scope: dict[str, Any]) -> bool:
    for name, value in scope.get("headers", []):
        if name == b"content-type":
            return b"json" in value.lower()
    return False


def _replay(bodies: list[bytes], then: dict[str, Any] | None) -> Any:
    """A ``receive`` that hands the buffered body over once, then ``then`` (or a disconnect)."""
    pending = [{"type": "http.request", "body": b"".join(bodies), "more_body": False}] if bodies else []
    if then is not None:
        pending.append(then)

    async def receive() -> dict[str, Any]:
        if pending:
            return pending.pop(0)
        return {"type": "http.disconnect"}

    return receive


def _lone_surrogate_path(body: bytes) -> str | None:
    """``body.<path>`` of the first string (or key) with a lone surrogate, or ``None`` (also for bad JSON,
    which the framework reports itself)."""
    if b"\\u" not in body and b"\\U" not in body:
        return None
    try:
        value = json.loads(body)
    except (ValueError, UnicodeDecodeError):
        return None
    stack: list[tuple[str, Any]] = [("body", value)]
    while stack:
        at, item = stack.pop()
        if isinstance(item, dict):
            for key, child in item.items():
                stack.append((at, key))
                stack.append((f"{at}.{key}", child))
        elif isinstance(item, list):
            stack.extend((f"{at}[{i}]", child) for i, child in enumerate(item))
        elif isinstance(item, str):
            try:
                item.encode("utf-8")
            except UnicodeEncodeError:
                return at.encode("utf-8", "backslashreplace").decode("utf-8")
    return None

"""The bearer token is checked before the body is read (docs/SECURITY.md, "Who may do what")."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api import create_app
from server.db.migrate import upgrade
from server.services import Services
from tests.server.api.test_api_line_types import CUSTOM
from tests.server.api_support import make_settings

TOKEN = "gate-token-0123456789"
#: 6 MB of JSON nested 3 million levels deep: expensive to read and too deep for Python's parser.
DEEP = b'{"a":' + b"[" * 3_000_000 + b"]" * 3_000_000 + b"}"


@pytest.fixture
def guarded(tmp_path):
    services = Services(make_settings(tmp_path, api_token=TOKEN))
    upgrade(services.db.engine)
    try:
        yield create_app(services=services)
    finally:
        services.close()


def _call(app: Any, method: str, path: str, body: bytes, *, token: str | None = None) -> tuple[int, int, dict]:
    """Run one request through the ASGI app; returns (status, how often it called receive, headers)."""
    reads = 0

    async def receive() -> dict[str, Any]:
        nonlocal reads
        reads += 1
        return {"type": "http.request", "body": body, "more_body": False}

    sent: list[dict[str, Any]] = []

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)

    headers = [
        (b"host", b"127.0.0.1"),
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
    ]
    if token is not None:
        headers.append((b"authorization", f"Bearer {token}".encode()))
    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": method,
        "scheme": "http",
        "path": path,
        "raw_path": path.encode(),
        "query_string": b"",
        "root_path": "",
        "headers": headers,
        "client": ("127.0.0.1", 50000),
        "server": ("127.0.0.1", 8000),
    }
    asyncio.run(app(scope, receive, send))
    start = next(m for m in sent if m["type"] == "http.response.start")
    return start["status"], reads, {k.decode(): v.decode() for k, v in start["headers"]}


@pytest.mark.parametrize("token", [None, "wrong-token"])
@pytest.mark.parametrize(
    "method, path", [("POST", "/api/line-types"), ("POST", "/api/models/upload"), ("PATCH", "/api/line-types/x")]
)
def test_a_mutation_without_the_token_is_refused_before_its_body_is_read(guarded, method, path, token):
    status, reads, headers = _call(guarded, method, path, DEEP, token=token)
    assert status == 401 and reads == 0
    assert headers["www-authenticate"] == "Bearer"


def test_a_huge_body_without_the_token_is_a_401_not_a_parse_error(guarded):
    many_keys = b'{"npz_base64":"AAAA","manifest":{' + b",".join(b'"%d":0' % i for i in range(300_000)) + b"}}"
    with TestClient(guarded) as client:
        for body in (DEEP, many_keys, b'{"name": '):
            response = client.post("/api/models/upload", content=body, headers={"content-type": "application/json"})
            assert response.status_code == 401, response.text
            assert response.json()["error"] == "unauthorized" and response.json()["field"] == "Authorization"


def test_the_token_or_a_safe_method_still_reaches_the_route(guarded):
    assert _call(guarded, "POST", "/api/line-types", DEEP)[:2] == (401, 0)
    status, reads, _ = _call(guarded, "POST", "/api/line-types", b'{"name": ', token=TOKEN)
    assert status == 400 and reads >= 1
    assert _call(guarded, "GET", "/api/line-types", b"")[0] == 200
    with TestClient(guarded) as client:
        created = client.post("/api/line-types", json=CUSTOM, headers={"Authorization": f"Bearer {TOKEN}"})
        assert created.status_code == 201

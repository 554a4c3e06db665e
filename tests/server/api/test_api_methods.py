"""HEAD works wherever GET does, OPTIONS lists the methods, a 405 names them all (QA finding 13)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from server.api import create_app
from server.db.migrate import upgrade
from server.services import Services
from tests.server.api_support import make_settings


@pytest.mark.parametrize("path", ["/api/line-types", "/api/line-types/A", "/api/health", "/api/jobs", "/", "/docs"])
def test_head_answers_like_get_without_a_body(client, path):
    get = client.get(path)
    head = client.head(path)
    assert head.status_code == get.status_code == 200
    assert head.content == b""
    assert head.headers["content-type"] == get.headers["content-type"]
    if "content-length" in get.headers:
        assert head.headers["content-length"] == get.headers["content-length"]


def test_head_of_an_unknown_id_is_a_404(client):
    assert client.head("/api/line-types/nope").status_code == 404


def test_head_needs_no_token(tmp_path):
    services = Services(make_settings(tmp_path, api_token="head-token-0123456789"))
    upgrade(services.db.engine)
    try:
        with TestClient(create_app(services=services)) as client:
            assert client.head("/api/line-types").status_code == 200
            assert client.options("/api/line-types").status_code == 204
    finally:
        services.close()


def test_options_lists_the_methods_of_the_path(client):
    response = client.options("/api/line-types")
    assert response.status_code == 204
    assert response.headers["allow"] == "GET, HEAD, OPTIONS, POST"
    assert client.options("/api/line-types/A").headers["allow"] == "DELETE, GET, HEAD, OPTIONS, PATCH"
    assert client.options("/api/nope").status_code == 404


def test_a_405_allows_head_and_options_too(client):
    response = client.delete("/api/health")
    assert response.status_code == 405 and response.headers["allow"] == "GET, HEAD, OPTIONS"

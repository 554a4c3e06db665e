"""Security defaults and bad input: token on mutations, body limit, CORS off, malformed JSON, unknown ids."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from server.api import create_app
from server.cli.serve import is_loopback
from server.db.migrate import upgrade
from server.services import Services
from tests.server.api.test_api_line_types import CUSTOM
from tests.server.api_support import make_settings


@pytest.fixture
def make_client(tmp_path):
    opened: list[Services] = []

    def build(**overrides) -> TestClient:
        services = Services(make_settings(tmp_path / f"s{len(opened)}", **overrides))
        upgrade(services.db.engine)
        opened.append(services)
        return TestClient(create_app(services=services))

    yield build
    for services in opened:
        services.close()


def test_token_guards_mutations_only(make_client):
    with make_client(api_token="s3cret") as client:
        assert client.get("/api/line-types").status_code == 200
        missing = client.post("/api/line-types", json=CUSTOM)
        assert missing.status_code == 401 and missing.json()["field"] == "Authorization"
        wrong = client.post("/api/line-types", json=CUSTOM, headers={"Authorization": "Bearer nope"})
        assert wrong.status_code == 401
        assert client.get("/api/line-types", params={"builtin": False}).json()["total"] == 0
        ok = client.post("/api/line-types", json=CUSTOM, headers={"Authorization": "Bearer s3cret"})
        assert ok.status_code == 201
        assert client.delete("/api/line-types/C-20").status_code == 401


def test_oversized_bodies_are_refused_and_nothing_is_stored(make_client):
    with make_client(max_body_bytes=2048) as client:
        big = dict(CUSTOM, name="x" * 10)
        response = client.post(
            "/api/line-types", content=b'{"name": "' + b"x" * 5000 + b'"}', headers={"content-type": "application/json"}
        )
        assert response.status_code == 413 and response.json()["error"] == "too_large"
        assert response.json()["allowed"] == "<= 2048 bytes"

        def chunks():
            yield b'{"name": "'
            yield b"y" * 4000
            yield b'"}'

        streamed = client.post("/api/line-types", content=chunks(), headers={"content-type": "application/json"})
        assert streamed.status_code == 413
        assert client.post("/api/line-types", json=big).status_code == 201
        assert client.get("/api/line-types", params={"builtin": False}).json()["total"] == 1


def test_cors_is_off_unless_configured(make_client):
    headers = {"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"}
    with make_client() as client:
        assert "access-control-allow-origin" not in client.get("/api/health", headers=headers).headers
    with make_client(cors_origins=["http://studio.example"]) as client:
        allowed = client.get("/api/health", headers={"Origin": "http://studio.example"})
        assert allowed.headers["access-control-allow-origin"] == "http://studio.example"
        other = client.get("/api/health", headers={"Origin": "http://evil.example"})
        assert "access-control-allow-origin" not in other.headers


def test_malformed_json_is_a_400_and_wrong_types_are_clear_422s(client):
    response = client.post("/api/line-types", content=b'{"name": ', headers={"content-type": "application/json"})
    assert response.status_code == 400 and response.json()["error"] == "bad_request"
    assert response.json()["field"] == "body" and "not valid JSON" in response.json()["message"]
    response = client.post("/api/training-jobs", json={"dataset_ids": "ds_1"})
    assert response.status_code == 422 and response.json()["field"] == "body.dataset_ids"
    response = client.get("/api/datasets", params={"limit": 100000})
    assert response.status_code == 422 and response.json()["field"] == "query.limit"
    assert response.json()["allowed"] == "<= 500"


@pytest.mark.parametrize(
    "path",
    [
        "/api/datasets/ds_nope",
        "/api/models/mdl_nope",
        "/api/runs/run_nope",
        "/api/sweeps/swp_nope",
        "/api/jobs/job_nope",
        "/api/recordings/rec_nope",
        "/api/line-types/nope",
        "/api/models/mdl_nope/confusion",
        "/api/datasets/ds_nope/export",
        "/api/runs/run_nope/trace",
    ],
)
def test_unknown_ids_are_404_naming_the_field(client, path):
    response = client.get(path)
    assert response.status_code == 404 and response.json()["field"], response.text


def test_cancel_of_unknown_job_is_404(client):
    assert client.post("/api/jobs/job_nope/cancel").status_code == 404


def test_export_format_must_be_known(client):
    response = client.get("/api/datasets/ds_x/export", params={"format": "../../etc/passwd"})
    assert response.status_code == 422 and response.json()["field"] == "query.format"


def test_loopback_detection():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.10")


def test_serve_refuses_a_public_bind_without_token(monkeypatch, capsys, tmp_path):
    from server.cli import main

    monkeypatch.setenv("LIVELINE_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.delenv("LIVELINE_API_TOKEN", raising=False)
    assert main(["serve", "--host", "0.0.0.0", "--no-studio"]) == 2
    assert "LIVELINE_API_TOKEN" in capsys.readouterr().err
    assert not (tmp_path / "data").exists()


def test_landing_page_is_served(client):
    response = client.get("/")
    assert response.status_code == 200 and "text/html" in response.headers["content-type"]

"""Hostile and careless requests: each gets a clear 4xx/503 in the JSON error shape and stores nothing."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from learning import LVQClassifier, save_model
from server.api import create_app
from server.db.migrate import upgrade
from server.services import Services
from server.settings import MIN_TOKEN_CHARS, Settings
from tests.server.api.state import hostile_dataset_upload, stored_state, upload_body

TOKEN = "t" * MIN_TOKEN_CHARS
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _settings(tmp_path: Path, **overrides) -> Settings:
    values = {"data_dir": tmp_path / "data", "dask_scheduler": "threads", "database_url": "", "api_token": TOKEN}
    values["allowed_hosts"] = ["testserver"]  # the Host name Starlette's TestClient sends
    return Settings(_env_file=None, **{**values, "cors_origins": [], **overrides})


@pytest.fixture
def gate() -> Iterator[threading.Event]:
    event = threading.Event()
    yield event
    event.set()


@pytest.fixture
def services(tmp_path, gate) -> Iterator[Services]:
    services = Services(_settings(tmp_path))
    services.jobs.register("hold", lambda ctx, **params: gate.wait(30) and None)
    upgrade(services.db.engine)
    services.start()
    yield services
    gate.set()
    services.close()


@pytest.fixture
def client(services) -> Iterator[TestClient]:
    with TestClient(create_app(services=services), headers=AUTH, raise_server_exceptions=False) as c:
        yield c


@pytest.fixture(scope="module")
def model_npz(tmp_path_factory) -> Path:
    rng = np.random.default_rng(0)
    y = np.repeat(np.arange(1, 19), 4)
    model = LVQClassifier(random_state=0, max_epochs=2).fit(rng.normal(size=(len(y), 5)) + y[:, None], y)
    return save_model(model, tmp_path_factory.mktemp("model") / "m")


@pytest.fixture(scope="module")
def narrow_model_npz(tmp_path_factory) -> Path:
    rng = np.random.default_rng(0)
    y = np.repeat(np.arange(1, 19), 3)
    model = LVQClassifier(random_state=0, max_epochs=1, n_prototypes=18).fit(rng.normal(size=(len(y), 3)), y)
    return save_model(model, tmp_path_factory.mktemp("narrow") / "m")


def _refused(client, services, method: str, url: str, status: int = 422, **kwargs) -> dict:
    if "json" in kwargs:  # escaped by json.dumps, so lone surrogates travel as a client can send them
        kwargs["content"] = json.dumps(kwargs.pop("json"))
        kwargs["headers"] = {"content-type": "application/json"}
    before = stored_state(services)
    response = client.request(method, url, **kwargs)
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/json")
    assert stored_state(services) == before, "a refused request changed the stored state"
    return response.json()


# ---- uploads -------------------------------------------------------------------------------------
def test_huge_declared_text_column_is_refused_without_allocating(client, services):
    body = hostile_dataset_upload("<U536870911", 16)
    assert len(body["npz_base64"]) < 4000  # 32 GiB promised by a tiny request
    error = _refused(client, services, "POST", "/api/datasets/upload", json=body)
    assert error["field"] == "upload.npz[line]" and error["allowed"] == "<= 128"


def test_many_bytes_of_long_text_are_refused(client, services):
    body = hostile_dataset_upload("<U5000000", 10, fill=True)  # 200 MB of zeros, ~300 kB compressed
    assert len(body["npz_base64"]) < 1_000_000
    error = _refused(client, services, "POST", "/api/datasets/upload", json=body)
    assert error["field"] == "upload.npz[line]"


@pytest.mark.parametrize("chars", [65, 100_000])
def test_line_names_longer_than_stored_are_refused(client, services, chars):
    body = hostile_dataset_upload(f"<U{chars}", 1, fill=True)
    assert _refused(client, services, "POST", "/api/datasets/upload", json=body)["field"] == "upload.npz[line]"


@pytest.mark.parametrize("where", ["provenance", "metrics", "name"])
def test_lone_surrogate_in_a_model_upload_stores_nothing(client, services, model_npz, where):
    if where == "name":
        body = dict(upload_body(model_npz), name="m\ud800")
    else:
        body = upload_body(model_npz, **{where: {"note": "bad \ud800 text"}})
    error = _refused(client, services, "POST", "/api/models/upload", json=body)
    assert error["allowed"] == "valid Unicode text" and error["field"].startswith("body.")


def test_lone_surrogate_in_a_dataset_manifest_stores_nothing(client, services, tmp_path):
    from tests.server.api_support import synthetic_dataset

    path = synthetic_dataset(per_class=2).save(tmp_path / "d")
    body = upload_body(path, meta={"operator": "\udfff"})
    error = _refused(client, services, "POST", "/api/datasets/upload", json=body)
    assert error["field"] == "body.manifest.meta.operator"


def test_lone_surrogate_in_ids_is_a_422_not_a_driver_error(client, services):
    _refused(client, services, "POST", "/api/datasets", json={"recording_ids": ["\ud800"]})
    _refused(client, services, "POST", "/api/training-jobs", json={"dataset_ids": ["x\ud800"]})


@pytest.mark.parametrize(
    ("metrics", "field"),
    [
        ({"confusion": "abc"}, "manifest.metrics.confusion"),
        ({"per_class_recall": "zz"}, "manifest.metrics.per_class_recall"),
        ({"accuracy": 2.0}, "manifest.metrics.accuracy"),
    ],
)
def test_model_metrics_that_would_break_reads_are_refused(client, services, model_npz, metrics, field):
    error = _refused(client, services, "POST", "/api/models/upload", json=upload_body(model_npz, metrics=metrics))
    assert error["field"] == f"upload.{field}"


def test_model_for_other_features_is_refused_at_upload(client, services, narrow_model_npz):
    error = _refused(client, services, "POST", "/api/models/upload", json=upload_body(narrow_model_npz))
    assert error["field"] == "upload.npz[prototypes]" and error["allowed"] == "(S1, 5)"


# ---- names and text ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["   ", "a\x00b", "tab\there", "x" * 129])
def test_job_names_are_checked_at_submit(client, services, name):
    for url, body in (
        ("/api/training-jobs", {"dataset_ids": ["d"], "name": name}),
        ("/api/generation-jobs", {"source_dataset_id": "d", "target_line": "B", "name": name}),
    ):
        error = _refused(client, services, "POST", url, json=body)
        assert error["field"] == "body.name" and ("printable" in error["allowed"] or "128" in error["allowed"])


@pytest.mark.parametrize("name", [".", "..", "...", "a/b", " ", "x" * 65])
def test_line_type_names_must_be_usable_as_path_segments(client, services, name):
    from tests.server.api.test_api_line_types import CUSTOM

    error = _refused(client, services, "POST", "/api/line-types", json=dict(CUSTOM, name=name))
    assert error["field"] == "body.name"


def test_names_are_usable_in_the_routes_that_take_them(client):
    from tests.server.api.test_api_line_types import CUSTOM

    for name in ("a.b", "C_20", "x-1.2", "9kV"):
        assert client.post("/api/line-types", json=dict(CUSTOM, name=name)).status_code == 201
        assert client.get(f"/api/line-types/{name}").json()["name"] == name


def test_free_text_is_bounded(client, services, model_npz):
    body = upload_body(model_npz, provenance={"note": "x" * 10_001})
    error = _refused(client, services, "POST", "/api/models/upload", json=body)
    assert error["field"] == "body.manifest.provenance.note" and error["allowed"] == "<= 10000 characters"


def test_probe_cases_must_not_repeat(client, services):
    error = _refused(client, services, "POST", "/api/probe-jobs", json={"line": "A", "cases": [3, 3]})
    assert error["field"] == "body.cases" and error["allowed"] == "distinct cases 1..18"


def test_sweep_axes_must_not_repeat(client, services):
    base = {"model_ids": ["m"], "lines": ["A"], "conditions": [1], "seeds": [0]}
    for axis, values in (
        ("lines", ["A", "B", "A"]),
        ("seeds", [1, 1]),
        ("conditions", [2, 2]),
        ("model_ids", ["m", "m"]),
    ):
        error = _refused(client, services, "POST", "/api/sweeps", json={**base, axis: values})
        assert error["field"] == f"body.{axis}" and error["allowed"] == "distinct values"


# ---- errors point at the cause -------------------------------------------------------------------
def test_union_errors_report_the_branch_meant(client, services):
    error = _refused(
        client, services, "POST", "/api/runs", json={"model_id": "m", "line": "A", "condition": {"x_offset_mm": 6.1}}
    )
    assert error["field"] == "body.condition.x_offset_mm" and error["allowed"] == "<= 6.0"
    error = _refused(client, services, "POST", "/api/runs", json={"model_id": "m", "line": "A", "condition": 7})
    assert error["field"] == "body.condition" and error["allowed"] == "<= 3"
    error = _refused(client, services, "POST", "/api/runs", json={"model_id": "m", "line": "..", "condition": 1})
    assert error["field"] == "body.line" and "dots" in error["allowed"]


def test_unknown_query_parameters_are_refused(client):
    response = client.get("/api/recordings", params={"line_name": "B"})
    assert response.status_code == 422 and response.json()["field"] == "query.line_name"
    assert "line" in response.json()["allowed"].split(", ")
    assert client.get("/api/recordings", params={"line": "B", "limit": 5}).status_code == 200
    assert client.get("/api/health", params={"x": 1}).status_code == 422


# ---- auth ----------------------------------------------------------------------------------------
def test_token_is_checked_before_the_body_is_parsed(services):
    with TestClient(create_app(services=services)) as anonymous:
        for content in (b"{not json", b'{"name": 1}'):
            response = anonymous.post("/api/line-types", content=content, headers={"content-type": "application/json"})
            assert response.status_code == 401, response.text
            assert response.json()["field"] == "Authorization"


@pytest.mark.parametrize("token", ["", " ", "   \t", "short-token"])
def test_blank_or_short_tokens_do_not_allow_a_public_bind(tmp_path, token):
    settings = _settings(tmp_path, api_token=token)
    assert settings.bind_problem(host_is_loopback=False) is not None
    assert settings.bind_problem(host_is_loopback=True) is None
    assert _settings(tmp_path, api_token=" " + "k" * 16 + " ").bind_problem(host_is_loopback=False) is None


def test_blank_token_is_no_token(tmp_path):
    assert _settings(tmp_path, api_token="  ").api_token == ""


# ---- running jobs --------------------------------------------------------------------------------
def test_recording_in_use_by_a_running_job_cannot_be_deleted(client, services, gate):
    job = services.jobs.submit("hold")
    row = services.recordings.start("A", 1, operator="scripted", job_id=job.id)
    deadline = time.monotonic() + 30
    while services.jobs.get(job.id).state != "running" and time.monotonic() < deadline:
        time.sleep(0.02)
    error = _refused(client, services, "DELETE", f"/api/recordings/{row.id}", status=409)
    assert error["field"] == "recording_id" and job.id in error["message"]
    gate.set()
    services.jobs.wait(job.id, timeout_s=30)
    assert client.delete(f"/api/recordings/{row.id}").status_code == 204


# ---- storage -------------------------------------------------------------------------------------
def test_unwritable_storage_is_a_503_and_health_says_so(client, services, model_npz, monkeypatch):
    assert client.get("/api/health").json()["status"] == "ok"

    def read_only():
        return "the artifact store cannot be written (Read-only file system)"

    monkeypatch.setattr(services.store, "write_problem", read_only)
    health = client.get("/api/health")
    assert health.status_code == 503
    assert health.json()["status"] == "degraded" and "Read-only" in health.json()["storage_writable"]
    error = _refused(client, services, "POST", "/api/models/upload", status=503, json=upload_body(model_npz))
    assert error["error"] == "unavailable" and error["field"] == "storage"
    _refused(client, services, "POST", "/api/training-jobs", status=503, json={"dataset_ids": ["d"]})


def test_a_write_that_fails_with_erofs_is_a_json_503(client, services, model_npz, monkeypatch):
    import errno

    def erofs(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(services.store, "put_bytes", erofs)
    error = _refused(client, services, "POST", "/api/models/upload", status=503, json=upload_body(model_npz))
    assert error["error"] == "unavailable"


def test_unexpected_errors_answer_in_the_json_shape(client, services, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("secret internal detail")

    monkeypatch.setattr(services.line_types, "list", broken)
    response = client.get("/api/line-types")
    assert response.status_code == 500 and response.json()["error"] == "internal"
    assert "secret" not in response.text


# ---- discoverability and honest names ------------------------------------------------------------
def test_conditions_and_probe_cases_are_discoverable(client):
    conditions = client.get("/api/conditions").json()
    assert [c["number"] for c in conditions["items"]] == [1, 2, 3]
    assert conditions["items"][1]["sleeve_roll_deg"] == 5.0 and conditions["limits"]["x_offset_mm"] == 6.0
    cases = client.get("/api/probe-cases").json()
    assert [c["number"] for c in cases] == list(range(1, 19))
    assert len({(c["dx"], c["dz"], c["dphi"]) for c in cases}) == 18


def test_probe_jobs_is_the_name_of_the_scripted_operator(client):
    bad = client.post("/api/probe-jobs", json={"line": "nope", "cases": [1]})
    assert bad.status_code in (404, 422), bad.text
    schema = client.get("/openapi.json").json()["paths"]
    assert "post" in schema["/api/probe-jobs"] and schema["/api/recordings"]["post"].get("deprecated") is True


def test_health_reports_each_part(client):
    health = client.get("/api/health").json()
    assert health["database_writable"] == "ok" and health["storage_writable"] == "ok"
    assert health["executor"] == "threads"
    json.dumps(health)


def test_models_filter_by_line_and_dataset(client, services, model_npz):
    from learning import load_model
    from tests.server.api_support import synthetic_dataset

    model, _ = load_model(model_npz)
    on_b = services.datasets.store(synthetic_dataset(per_class=2, line="B"), origin="upload", name="b")
    on_a = services.datasets.store(synthetic_dataset(per_class=2, line="A"), origin="upload", name="a")
    trained_b = services.models.store(model, name="on B", origin="training", dataset_ids=[on_b.id])
    services.models.store(model, name="on A", origin="training", dataset_ids=[on_a.id])
    assert client.get("/api/models").json()["total"] == 2
    for params in ({"line": "B"}, {"dataset": on_b.id}, {"line": "B", "dataset": on_b.id}):
        page = client.get("/api/models", params=params).json()
        assert [m["id"] for m in page["items"]] == [trained_b.id] and page["total"] == 1, params
    assert client.get("/api/models", params={"line": "C"}).json()["total"] == 0
    assert client.get("/api/models", params={"dataset": "ds_%"}).json()["total"] == 0  # no wildcard


def test_run_numbers_are_rounded_at_the_edge(client, services, model_npz):
    from server.workflows.insertion import InsertionResult

    model_id = services.models.upload(model_npz.read_bytes(), model_npz.with_suffix(".json").read_text()).id
    result = InsertionResult(
        success=True,
        event="inserted",
        insertion_time_s=8.905000000000504,
        final_depth_m=0.080123456,
        max_force_N=12.3456,
        timeline=[],
        decisions=[],
        trace={"time_s": np.arange(3.0), "wrench": np.zeros((3, 6))},
    )
    row = services.runs.store_live(model_id, "B", {"x_offset_mm": -1.0}, 9, result)
    run = client.get(f"/api/runs/{row.id}").json()
    assert run["insertion_time_s"] == 8.905 and run["final_depth_m"] == 0.08012
    assert run["final_depth_mm"] == 80.12 and run["max_force_N"] == 12.35
    assert row.insertion_time_s == 8.905000000000504  # stored as measured


def test_a_read_only_database_is_a_json_503(client, services, monkeypatch):
    import sqlite3

    from sqlalchemy.exc import OperationalError

    from tests.server.api.test_api_line_types import CUSTOM

    def read_only(*args, **kwargs):
        raise OperationalError("INSERT", {}, sqlite3.OperationalError("attempt to write a readonly database"))

    monkeypatch.setattr(services.line_types, "create", read_only)
    error = _refused(client, services, "POST", "/api/line-types", status=503, json=CUSTOM)
    assert error["error"] == "unavailable" and error["field"] == "database"

"""Property-based fuzzing of every mutating endpoint: a refused request stores nothing.

Hypothesis builds bodies from each route's pydantic request schema: some fields keep a valid value,
others get hostile JSON (lone surrogates, control characters, dots, very long text, huge numbers,
wrong types, nesting, unknown keys); path parameters get hostile segments. Whatever the request, the
answer is never a 5xx, always JSON, and when it is a 4xx the database rows and the artifact files are
exactly as before (:func:`tests.server.api.state.stored_state`). Hand-written hostile npz files go
through both upload routes with the same check. The job manager is not started, so accepted job
requests stay queued and nothing changes behind the comparison's back.
"""

from __future__ import annotations

import base64
import io
import json
import zipfile
from collections.abc import Iterator
from typing import Any
from urllib.parse import quote

import numpy as np
import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from learning import safe_npz
from server.api import create_app
from server.api.schemas import data, jobs, line_types, runs, studies
from server.db.migrate import upgrade
from server.services import Services
from server.settings import Settings
from tests.server.api.state import hostile_dataset_upload, npy_header_only, stored_state, upload_body
from tests.server.api_support import synthetic_dataset

HOSTILE_TEXT = [
    "\ud800",
    "a\udfffb",
    "",
    " ",
    "\t\n",
    ".",
    "..",
    "a/b",
    "../../etc/passwd",
    "\x00",
    "ok\x1bname",
    "x" * 65,
    "y" * 129,
    "z" * 10_001,
    "Ω" * 64,
    "A",
    "1",
]
_leaf = st.one_of(
    st.sampled_from(HOSTILE_TEXT),
    st.text(max_size=20),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=False, allow_infinity=False),
    st.booleans(),
    st.none(),
)
HOSTILE_JSON = st.recursive(
    _leaf,
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.sampled_from(HOSTILE_TEXT), children, max_size=3)
    ),
    max_leaves=12,
)
_SCHEMAS: dict[str, type[BaseModel]] = {
    name: obj
    for module in (data, jobs, line_types, runs, studies)
    for name, obj in vars(module).items()
    if isinstance(obj, type) and issubclass(obj, BaseModel)
}
#: One valid value per field name, so hostile fields are mixed with fields that pass.
_VALID: dict[str, Any] = {
    "name": "fuzz",
    "outer_diameter_mm": 20.0,
    "bending_stiffness_Nm2": 12.0,
    "linear_density_kg_m": 0.5,
    "friction": 0.3,
    "clearance_mm": 1.0,
    "sleeve_length_mm": 100.0,
    "line": "A",
    "target_line": "B",
    "cases": [1],
    "seed": 0,
    "recording_ids": ["r"],
    "dataset_ids": ["d"],
    "source_dataset_id": "d",
    "model_id": "m",
    "model_ids": ["m"],
    "lines": ["A"],
    "condition": 1,
    "conditions": [1],
    "seeds": [0],
    "manifest": {"format": "liveline-dataset"},
    "npz_base64": "AAAA",
}


def _settings(tmp_path) -> Settings:
    values = {"data_dir": tmp_path / "data", "dask_scheduler": "threads", "database_url": "", "api_token": ""}
    values["allowed_hosts"] = ["testserver"]  # the Host name Starlette's TestClient sends
    return Settings(_env_file=None, **values, cors_origins=[])


@pytest.fixture(scope="module")
def services(tmp_path_factory) -> Iterator[Services]:
    services = Services(_settings(tmp_path_factory.mktemp("fuzz")))
    upgrade(services.db.engine)
    services.datasets.store(synthetic_dataset(per_class=2), origin="upload", name="seed data")
    yield services  # the job manager is never started: accepted jobs stay queued
    services.close()


@pytest.fixture(scope="module")
def client(services) -> Iterator[TestClient]:
    with TestClient(create_app(services=services), raise_server_exceptions=False) as c:
        yield c


def _mutating_routes() -> list[tuple[str, str, str | None]]:
    app = create_app(_settings_for_schema())
    routes = []
    for path, operations in app.openapi()["paths"].items():
        for method, operation in operations.items():
            if method in ("get", "head"):
                continue
            ref = operation.get("requestBody", {}).get("content", {}).get("application/json", {}).get("schema", {})
            routes.append((method.upper(), path, ref.get("$ref", "").rsplit("/", 1)[-1] or None))
    return routes


def _settings_for_schema() -> Settings:
    import tempfile
    from pathlib import Path

    return _settings(Path(tempfile.mkdtemp(prefix="liveline-fuzz-schema-")))


ROUTES = _mutating_routes()


@st.composite
def _body(draw: st.DrawFn, schema_name: str | None) -> Any:
    if schema_name is None:
        return draw(st.none() | HOSTILE_JSON)
    fields = list(_SCHEMAS[schema_name].model_fields)
    body: dict[str, Any] = {}
    for field in fields:
        choice = draw(st.sampled_from(("valid", "hostile", "absent")))
        if choice == "valid" and field in _VALID:
            body[field] = _VALID[field]
        elif choice == "hostile":
            body[field] = draw(HOSTILE_JSON)
    if draw(st.booleans()):
        body[draw(st.sampled_from(HOSTILE_TEXT))] = draw(HOSTILE_JSON)
    return body


def _send(client: TestClient, method: str, path: str, body: Any, segment: str) -> Any:
    url = path
    while "{" in url:
        start, end = url.index("{"), url.index("}")
        url = url[:start] + quote(segment.encode("utf-8", "surrogatepass"), safe="") + url[end + 1 :]
    content = None if body is None else json.dumps(body)
    return client.request(method, url, content=content, headers={"content-type": "application/json"})


def _check(client: TestClient, services: Services, send: Any) -> None:
    before = stored_state(services)
    response = send()
    assert response.status_code < 500, response.text
    assert response.headers["content-type"].startswith("application/json") or response.status_code == 204
    if response.status_code >= 400:
        assert stored_state(services) == before, f"{response.status_code} {response.text[:300]} changed the state"


@pytest.mark.parametrize(("method", "path", "schema_name"), ROUTES, ids=[f"{m} {p}" for m, p, _ in ROUTES])
@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(data=st.data())
def test_refused_requests_store_nothing(client, services, method, path, schema_name, data):
    body = data.draw(_body(schema_name), label="body")
    segment = data.draw(st.sampled_from(HOSTILE_TEXT), label="path segment")
    _check(client, services, lambda: _send(client, method, path, body, segment))


def _archive(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, payload in members.items():
            archive.writestr(name, payload)
    return buf.getvalue()


def _with_npz(npz: bytes, manifest: dict[str, Any]) -> dict[str, Any]:
    manifest = dict(manifest, npz_sha256=safe_npz.sha256_hex(npz))
    return {"npz_base64": base64.b64encode(npz).decode(), "manifest": manifest}


def _hostile_uploads(tmp_path) -> list[tuple[str, dict[str, Any]]]:
    path = synthetic_dataset(per_class=2).save(tmp_path / "d")
    manifest = json.loads(path.with_suffix(".json").read_text())
    good = path.read_bytes()
    obj = io.BytesIO()
    np.save(obj, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    return [
        ("32 GiB text column", hostile_dataset_upload("<U536870911", 16)),
        ("200 MB text column", hostile_dataset_upload("<U5000000", 10, fill=True)),
        ("huge float column", _with_npz(_archive({"X.npy": npy_header_only("<f8", (10**12, 5))}), manifest)),
        ("pickled objects", _with_npz(_archive({"X.npy": obj.getvalue()}), manifest)),
        ("zip slip member", _with_npz(_archive({"../../evil.npy": good[:100]}), manifest)),
        ("header without data", _with_npz(_archive({"X.npy": npy_header_only("<f8", (10**6, 5))}), manifest)),
        ("not a zip", _with_npz(b"PK\x03\x04 garbage", manifest)),
        (
            "wrong checksum",
            {
                **upload_body(path),
                "npz_base64": base64.b64encode(good[:50] + bytes([good[50] ^ 1]) + good[51:]).decode(),
            },
        ),
        ("surrogate meta", upload_body(path, meta={"k": "\ud800"})),
        ("bad base64", {"npz_base64": "!!!!", "manifest": manifest}),
    ]


def test_hostile_npz_files_store_nothing(client, services, tmp_path):
    for url in ("/api/datasets/upload", "/api/models/upload"):
        for label, body in _hostile_uploads(tmp_path):
            response = None

            def send(body=body, url=url):
                nonlocal response
                response = client.post(url, content=json.dumps(body), headers={"content-type": "application/json"})
                return response

            _check(client, services, send)
            assert response is not None and 400 <= response.status_code < 500, (url, label, response.text[:200])


def _hostile_models(tmp_path) -> list[tuple[str, dict[str, Any]]]:
    """Model uploads with a valid manifest whose npz declares far too much, so only the npz checks refuse."""
    from learning import LVQClassifier, save_model

    rng = np.random.default_rng(0)
    y = np.repeat(np.arange(1, 19), 2)
    model = LVQClassifier(random_state=0, max_epochs=1, n_prototypes=18).fit(rng.normal(size=(len(y), 5)), y)
    path = save_model(model, tmp_path / "m")
    manifest = json.loads(path.with_suffix(".json").read_text())
    members = {
        "prototype_class_index.npy": npy_header_only("<i8", (18,)) + np.arange(18, dtype="<i8").tobytes(),
        "classes.npy": npy_header_only("<i8", (18,)) + np.arange(1, 19, dtype="<i8").tobytes(),
    }
    return [
        (label, _with_npz(_archive({**members, "prototypes.npy": npy_header_only(dtype, shape)}), manifest))
        for label, dtype, shape in (
            ("10^12 prototypes", "<f8", (10**12, 5)),
            ("32 GiB of text prototypes", "<U536870911", (16,)),
            ("overflowing shape", "<f8", (2**40, 2**40)),
        )
    ]


def test_hostile_model_npz_files_store_nothing(client, services, tmp_path):
    for label, body in _hostile_models(tmp_path):
        response = None

        def send(body=body):
            nonlocal response
            response = client.post(
                "/api/models/upload", content=json.dumps(body), headers={"content-type": "application/json"}
            )
            return response

        _check(client, services, send)
        assert response is not None and response.status_code == 422, (label, response.text[:200])
        assert response.json()["field"] == "upload.npz[prototypes]", (label, response.json())

"""Request bodies are typed strictly: no coercion of booleans, strings or floats, no NaN/Infinity, and a
body that is not JSON is a 400 (QA findings 8 and 10)."""

from __future__ import annotations

import json

import pytest

from tests.server.api.state import stored_state
from tests.server.api.test_api_line_types import CUSTOM

RUN = {"model_id": "mdl_x", "line": "A", "condition": 1}


def _refused(client, services, url: str, body: dict | bytes, status: int = 422) -> dict:
    """POST ``body`` (a dict is sent as Python's json.dumps writes it, NaN included); assert ``status``
    and that nothing was stored; return the error body."""
    content = body if isinstance(body, bytes) else json.dumps(body).encode()
    before = stored_state(services)
    response = client.post(url, content=content, headers={"content-type": "application/json"})
    assert response.status_code == status, response.text
    assert stored_state(services) == before, "a refused request changed the stored state"
    return response.json()


@pytest.mark.parametrize(
    "url, body, field",
    [
        ("/api/line-types", dict(CUSTOM, friction=True), "body.friction"),
        ("/api/line-types", dict(CUSTOM, friction="0.5"), "body.friction"),
        ("/api/line-types", dict(CUSTOM, friction=" 0.5 "), "body.friction"),
        ("/api/runs", dict(RUN, condition=True), "body.condition"),
        ("/api/runs", dict(RUN, condition="1"), "body.condition"),
        ("/api/runs", dict(RUN, condition=1.0), "body.condition"),
        ("/api/runs", dict(RUN, seed=True), "body.seed"),
        ("/api/runs", dict(RUN, seed=3.0), "body.seed"),
        ("/api/runs", dict(RUN, condition={"x_offset_mm": False}), "body.condition.x_offset_mm"),
        ("/api/datasets", {"recording_ids": ["rec_x"], "include_flagged": "yes"}, "body.include_flagged"),
        ("/api/datasets", {"recording_ids": ["rec_x"], "include_flagged": "false"}, "body.include_flagged"),
        ("/api/datasets", {"recording_ids": ["rec_x"], "include_flagged": 0}, "body.include_flagged"),
        ("/api/training-jobs", {"dataset_ids": ["ds_x"], "epochs": "3"}, "body.epochs"),
        ("/api/training-jobs", {"dataset_ids": ["ds_x"], "epochs": 3.0}, "body.epochs"),
        ("/api/training-jobs", {"dataset_ids": ["ds_x"], "learning_rate": "0.1"}, "body.learning_rate"),
        ("/api/probe-jobs", {"line": "A", "cases": [1.0]}, "body.cases.0"),
        ("/api/probe-jobs", {"line": "A", "build_dataset": 1}, "body.build_dataset"),
    ],
)
def test_wrong_json_types_are_refused_not_coerced(client, services, url, body, field):
    error = _refused(client, services, url, body)
    assert error["error"] == "invalid" and error["field"] == field, error
    assert error["allowed"], error


def test_an_empty_condition_object_is_refused(client, services):
    error = _refused(client, services, "/api/runs", dict(RUN, condition={}))
    assert error["field"] == "body.condition" and "x_offset_mm" in error["allowed"]
    sweep = {"model_ids": ["mdl_x"], "lines": ["A"], "conditions": [{}], "seeds": [0]}
    assert _refused(client, services, "/api/sweeps", sweep)["field"] == "body.conditions.0"


def test_json_integers_fill_float_fields_but_booleans_do_not(client, services):
    _refused(client, services, "/api/line-types", dict(CUSTOM, friction=True))
    response = client.post("/api/line-types", json=dict(CUSTOM, outer_diameter_mm=20, sleeve_length_mm=90))
    assert response.status_code == 201, response.text
    assert response.json()["outer_diameter_mm"] == 20.0


@pytest.mark.parametrize(
    "url, body, field",
    [
        ("/api/line-types", dict(CUSTOM, outer_diameter_mm=float("nan")), "body.outer_diameter_mm"),
        ("/api/line-types", dict(CUSTOM, outer_diameter_mm=float("-inf")), "body.outer_diameter_mm"),
        ("/api/training-jobs", {"dataset_ids": ["ds_x"], "learning_rate": float("nan")}, "body.learning_rate"),
        ("/api/runs", dict(RUN, condition={"x_offset_mm": float("nan")}), "body.condition.x_offset_mm"),
        ("/api/line-types", json.dumps(CUSTOM).replace("20.0", "1e400").encode(), "body.outer_diameter_mm"),
    ],
)
def test_non_finite_numbers_are_reported_as_not_finite(client, services, url, body, field):
    error = _refused(client, services, url, body)
    assert error["field"] == field and "finite" in error["message"], error
    assert error["allowed"] == "a finite number"


@pytest.mark.parametrize("body", [b'{"name": "x",', b"{", b"not json", b'{"name": "x"} trailing'])
def test_malformed_json_is_a_400_naming_the_body(client, services, body):
    error = _refused(client, services, "/api/line-types", body, status=400)
    assert error["error"] == "bad_request" and error["field"] == "body"
    assert "not valid JSON" in error["message"] and error["allowed"] == "a JSON document"

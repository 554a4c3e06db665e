"""New names cannot be look-alikes of other names and are safe in URLs, files and CSV (QA finding 11)."""

from __future__ import annotations

import json

import pytest

from tests.server.api.state import stored_state
from tests.server.api.test_api_line_types import CUSTOM


def _post(client, url: str, body: dict):
    return client.post(url, content=json.dumps(body).encode(), headers={"content-type": "application/json"})


@pytest.mark.parametrize(
    "name",
    [
        " A",
        "A ",
        "Ａ",
        "a",
        "b",
        "oc-60SQ",
        " C-20",
        "C-20 ",
        "C 20",
        "a?b",
        "a#b",
        "%2e%2e",
        "a\\b",
        "=1+1",
        "@x",
        "-x",
        ".hidden",
        "Ω-line",
        "ﬁne",
    ],
)
def test_look_alike_or_unsafe_line_type_names_are_refused(client, services, name):
    before = stored_state(services)
    response = _post(client, "/api/line-types", dict(CUSTOM, name=name))
    assert response.status_code == 422, response.text
    assert response.json()["field"] == "body.name" and "A-Z" in response.json()["allowed"]
    assert stored_state(services) == before


def test_a_built_in_name_is_a_conflict_and_its_other_case_is_invalid(client):
    response = _post(client, "/api/line-types", dict(CUSTOM, name="A"))
    assert response.status_code == 409 and response.json()["field"] == "name"
    response = _post(client, "/api/line-types", dict(CUSTOM, name="hal-240SQ"))
    assert response.status_code == 422 and "HAL-240sq" in response.json()["message"], response.text


def test_a_rename_follows_the_same_rules(client):
    assert _post(client, "/api/line-types", CUSTOM).status_code == 201
    for name in ("b", "C-20 ", "Ｃ-20"):
        response = client.patch("/api/line-types/C-20", json={"name": name})
        assert response.status_code == 422 and response.json()["field"] == "body.name", response.text


def test_a_stored_name_in_another_case_is_a_conflict_on_create_and_rename(client, services):
    assert _post(client, "/api/line-types", CUSTOM).status_code == 201  # "C-20"
    assert _post(client, "/api/line-types", dict(CUSTOM, name="D-20")).status_code == 201
    before = stored_state(services)
    response = _post(client, "/api/line-types", dict(CUSTOM, name="c-20"))
    assert response.status_code == 409 and response.json()["field"] == "name", response.text
    assert "C-20" in response.json()["message"]
    response = client.patch("/api/line-types/D-20", json={"name": "c-20"})
    assert response.status_code == 409 and response.json()["field"] == "name", response.text
    assert stored_state(services) == before
    # A line type may be renamed to another case of its own name.
    assert client.patch("/api/line-types/C-20", json={"name": "c-20"}).status_code == 200


def test_inline_line_objects_follow_the_same_rules(client):
    response = _post(client, "/api/runs", {"model_id": "mdl_x", "line": dict(CUSTOM, name="a"), "condition": 1})
    assert response.status_code == 422 and response.json()["field"] == "body.line.name", response.text


@pytest.mark.parametrize("name", [" run", "run ", "ｒｕｎ", "Ａ"])
def test_display_names_have_no_surrounding_blanks_and_are_nfkc(client, services, name):
    for url, body in (
        ("/api/training-jobs", {"dataset_ids": ["ds_x"], "name": name}),
        ("/api/datasets", {"recording_ids": ["rec_x"], "name": name}),
        ("/api/sweeps", {"model_ids": ["m"], "lines": ["A"], "conditions": [1], "seeds": [0], "name": name}),
    ):
        before = stored_state(services)
        response = _post(client, url, body)
        assert response.status_code == 422 and response.json()["field"] == "body.name", response.text
        assert stored_state(services) == before


def test_display_names_may_hold_inner_spaces_and_other_scripts_but_no_trailing_blank(client):
    response = _post(client, "/api/training-jobs", {"dataset_ids": ["ds_nope"], "name": "Ω run 2"})
    assert response.status_code == 404, response.text  # past the schema: the dataset is what is missing
    response = _post(client, "/api/training-jobs", {"dataset_ids": ["ds_nope"], "name": "Ω run 2 "})
    assert response.status_code == 422, response.text

"""``/api/studies``: a tiny transfer study runs to its report and heat map; bad requests are refused with
422 naming the field; a study can be cancelled through its job; unknown ids are 404."""

from __future__ import annotations

import pytest

from server.workflows.study import MAX_INSERTIONS, MODEL_KINDS
from tests.server.api_support import SHORT_LINE, TINY_PROTOCOL, wait_http_job

TINY_STUDY = {"source": SHORT_LINE, "targets": [SHORT_LINE], "conditions": [1], "seeds": 1, "protocol": TINY_PROTOCOL}


@pytest.mark.slow
def test_tiny_study_reports_four_models_per_target_and_its_heat_map(client):
    response = client.post("/api/studies", json=TINY_STUDY)
    assert response.status_code == 202, response.text
    study = response.json()
    assert study["state"] in ("queued", "running") and study["report"] is None and study["heatmap_url"] is None
    assert client.get(f"/api/studies/{study['id']}/heatmap.png").status_code in (409, 200)
    job = wait_http_job(client, study["id"], timeout_s=300)
    assert job["state"] == "succeeded", job["error"]

    done = client.get(f"/api/studies/{study['id']}").json()
    assert done["state"] == "succeeded" and done["progress"] == 1.0
    cells = done["report"]["cells"]
    assert sorted(c["model"] for c in cells if c["target"] == "short") == sorted(MODEL_KINDS)
    assert set(done["report"]["accuracy"]["short"]) == set(MODEL_KINDS)
    assert done["report"]["settings"]["protocol"]["duration_s"] == TINY_PROTOCOL["duration_s"]
    assert "| short | 1.00 |" in done["markdown"]
    png = client.get(done["heatmap_url"])
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    assert png.content.startswith(b"\x89PNG")
    listed = client.get("/api/studies").json()
    assert listed["total"] == 1 and listed["items"][0]["id"] == study["id"]


@pytest.mark.parametrize(
    "field, change",
    [
        ("body.targets", {"targets": [SHORT_LINE, {**SHORT_LINE, "friction": 0.5}]}),
        ("body.targets", {"targets": ["A", "A"]}),
        ("body.targets", {"targets": []}),
        ("body.seeds", {"seeds": 0}),
        ("body.seeds", {"seeds": 101}),
        ("body.conditions", {"conditions": [1, 1]}),
        ("body.protocol.duration_s", {"protocol": {"duration_s": 0.01}}),
        ("body.probe_seed", {"probe_seed": -1}),
        ("targets[0]", {"targets": ["no-such-line"]}),
    ],
)
def test_bad_study_requests_are_422_naming_the_field_and_start_nothing(client, services, field, change):
    response = client.post("/api/studies", json={**TINY_STUDY, **change})
    assert response.status_code == 422, response.text
    error = response.json()
    assert error["field"] == field and error["allowed"], error
    assert services.jobs.list(kind="study") == []


def test_an_unknown_protocol_field_is_422_naming_it(client):
    response = client.post("/api/studies", json={**TINY_STUDY, "protocol": {"pace": 1}})
    assert response.status_code == 422 and response.json()["field"] == "body.protocol.pace"


def test_a_study_over_the_insertion_limit_is_422_naming_seeds(client, services):
    # Every built-in target (the default) × 4 models × 3 conditions × 100 seeds is over the limit.
    response = client.post("/api/studies", json={"source": "A", "seeds": 100})
    assert response.status_code == 422
    assert response.json()["field"] == "seeds" and str(MAX_INSERTIONS) in response.json()["allowed"]
    assert services.jobs.list(kind="study") == []


def test_a_study_is_cancelled_through_its_job(client):
    study = client.post("/api/studies", json=TINY_STUDY).json()
    assert client.post(f"/api/jobs/{study['id']}/cancel").status_code == 200
    job = wait_http_job(client, study["id"], timeout_s=60)
    assert job["state"] == "cancelled"
    assert client.get(f"/api/studies/{study['id']}").json()["report"] is None
    assert client.get(f"/api/studies/{study['id']}/heatmap.png").status_code == 409


def test_unknown_study_is_404_naming_study_id(client):
    for path in ("/api/studies/job-nope", "/api/studies/job-nope/heatmap.png"):
        response = client.get(path)
        assert response.status_code == 404 and response.json()["field"] == "study_id"

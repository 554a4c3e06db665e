"""Runs and sweeps through the API: queued as jobs, stored with their outcome and trace."""

from __future__ import annotations

import io

import numpy as np
import pytest

from sim.conditions import PAPER_CONDITIONS
from tests.server.api_support import SHORT_LINE, synthetic_dataset, wait_http_job, wait_job


@pytest.fixture
def model_id(services) -> str:
    dataset = services.datasets.store(synthetic_dataset(per_class=6), origin="upload", name="synthetic")
    job = wait_job(services, services.start_training([dataset.id], epochs=3).id)
    assert job.state.value == "succeeded", job
    return job.result["model_id"]


def test_headless_run_and_sweep_store_their_results(client, services, model_id):
    # A short custom sleeve keeps the insertion time budget (and so the test) short.
    short = dict(SHORT_LINE)
    assert client.post("/api/line-types", json=short).status_code == 201
    response = client.post("/api/runs", json={"model_id": model_id, "line": "short", "condition": 1, "seed": 4})
    assert response.status_code == 202, response.text
    run = response.json()
    assert run["status"] in ("queued", "running", "succeeded") and run["condition"] == PAPER_CONDITIONS[1].to_dict()
    job = wait_http_job(client, run["job_id"], timeout_s=300)
    assert job["state"] == "succeeded", job
    stored = client.get(f"/api/runs/{run['id']}").json()
    assert stored["status"] == "succeeded" and stored["success"] in (True, False) and stored["event"]
    assert stored["max_force_N"] >= 0 and stored["seed"] == 4 and stored["has_trace"]
    trace = np.load(io.BytesIO(client.get(f"/api/runs/{run['id']}/trace").content), allow_pickle=False)
    assert trace["wrench"].shape[1] == 6

    response = client.post(
        "/api/sweeps",
        json={"model_ids": [model_id], "lines": ["short"], "conditions": [{"x_offset_mm": 1.0}], "seeds": [4, 5]},
    )
    assert response.status_code == 202, response.text
    sweep = response.json()
    assert sweep["n_tasks"] == 2
    assert wait_http_job(client, sweep["job_id"], timeout_s=300)["state"] == "succeeded"
    done = client.get(f"/api/sweeps/{sweep['id']}").json()
    assert done["status"] == "succeeded" and done["n_done"] == 2
    assert done["summary"][0]["n"] == 2
    runs = client.get("/api/runs", params={"sweep_id": sweep["id"]}).json()
    assert runs["total"] == 2 and sorted(r["seed"] for r in runs["items"]) == [4, 5]


def test_live_runs_are_stored_through_the_services(services, model_id):
    from server.workflows.insertion import InsertionResult

    result = InsertionResult(
        success=True,
        event="inserted",
        insertion_time_s=4.2,
        final_depth_m=0.08,
        max_force_N=3.5,
        timeline=[{"time_s": 0.0, "kind": "state", "detail": "approach"}],
        decisions=[{"time_s": 0.1, "label": 7, "line_offset_m": [0, 0, 0], "sleeve_roll_rad": 0.0}],
        trace={"time_s": np.arange(3.0), "wrench": np.zeros((3, 6))},
    )
    row = services.runs.store_live(model_id, "B", {"x_offset_mm": -1.0}, 9, result)
    assert row.mode == "live" and row.success and row.insertion_time_s == 4.2
    assert services.runs.trace(row.id)["wrench"].shape == (3, 6)
    assert [e["kind"] for e in row.timeline] == ["state", "decision"]


def test_run_requests_are_validated(client, model_id):
    cases = (
        ({"model_id": "mdl_nope", "line": "A", "condition": 1}, 404, "model_id"),
        ({"model_id": model_id, "line": "nope", "condition": 1}, 422, "line"),
        ({"model_id": model_id, "line": "A", "condition": 4}, 422, "body.condition"),
        ({"model_id": model_id, "line": "A", "condition": {"x_offset_mm": 99}}, 422, "body.condition"),
        ({"model_id": model_id, "line": "A", "condition": 1, "seed": 2**40}, 422, "body.seed"),
    )
    for body, status, field in cases:
        response = client.post("/api/runs", json=body)
        assert response.status_code == status, response.text
        assert response.json()["field"].startswith(field), response.json()
    huge = client.post(
        "/api/sweeps",
        json={
            "model_ids": [model_id],
            "lines": ["A", "B"],
            "conditions": [{"x_offset_mm": k / 10} for k in range(50)],
            "seeds": list(range(1000)),
        },
    )
    assert huge.status_code == 422 and huge.json()["allowed"].startswith("a grid of at most")
    assert client.get("/api/runs").json()["total"] == 0
    assert client.get("/api/sweeps").json()["total"] == 0

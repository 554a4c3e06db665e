"""DELETE of datasets, models and runs (refused while in use; rows and files together or not at all) and
derived datasets (episodes dropped, datasets merged, provenance kept)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from server.db.models import Artifact, DatasetRow, Job
from server.exports import build
from server.workflows.insertion import InsertionResult
from tests.server.api_support import synthetic_dataset, wait_job


def _files(services, *artifact_ids) -> list[Path]:
    with services.db.read() as session:
        return [services.store.path_of(session.get(Artifact, a)) for a in artifact_ids]


def _busy_job(services, **params) -> str:
    with services.db.write() as session:
        job = Job(kind="train", state="running", params=params)
        session.add(job)
        session.flush()
        return job.id


@pytest.fixture
def dataset_row(services):
    return services.datasets.store(synthetic_dataset(per_class=4), origin="upload", name="synthetic")


@pytest.fixture
def model_id(services, dataset_row) -> str:
    job = wait_job(services, services.start_training([dataset_row.id], epochs=2).id)
    assert job.state.value == "succeeded", job
    return job.result["model_id"]


def _live_run(services, model_id: str):
    result = InsertionResult(
        success=True,
        event="inserted",
        insertion_time_s=1.0,
        final_depth_m=0.08,
        max_force_N=2.0,
        timeline=[],
        decisions=[],
        trace={"time_s": np.arange(3.0), "wrench": np.zeros((3, 6))},
    )
    return services.runs.store_live(model_id, "A", 1, 0, result)


def test_deleting_a_dataset_removes_its_row_and_files(client, services, dataset_row):
    files = _files(services, dataset_row.npz_artifact_id, dataset_row.manifest_artifact_id)
    assert all(p.exists() for p in files)
    assert client.delete(f"/api/datasets/{dataset_row.id}").status_code == 204
    assert client.get(f"/api/datasets/{dataset_row.id}").status_code == 404
    assert not any(p.exists() for p in files)
    assert not any(p.name.endswith(".deleting") for p in files[0].parent.iterdir())
    with services.db.read() as session:
        assert session.get(Artifact, dataset_row.npz_artifact_id) is None
    assert client.delete(f"/api/datasets/{dataset_row.id}").status_code == 404


def test_a_dataset_a_running_job_uses_is_not_deleted(client, services, dataset_row):
    job_id = _busy_job(services, dataset_ids=[dataset_row.id])
    response = client.delete(f"/api/datasets/{dataset_row.id}")
    assert response.status_code == 409 and job_id in response.text
    assert client.get(f"/api/datasets/{dataset_row.id}").status_code == 200
    assert all(p.exists() for p in _files(services, dataset_row.npz_artifact_id))


def test_a_failed_delete_leaves_row_and_files_as_they_were(services, dataset_row, monkeypatch):
    files = _files(services, dataset_row.npz_artifact_id, dataset_row.manifest_artifact_id)
    before = [p.read_bytes() for p in files]
    real_rename = Path.rename
    calls = []

    def failing_rename(self, target):
        calls.append(self)
        if len(calls) == 2:  # the second file cannot be moved aside: the transaction must roll back
            raise OSError("disk went away")
        return real_rename(self, target)

    monkeypatch.setattr(Path, "rename", failing_rename)
    with pytest.raises(OSError):
        services.datasets.delete(dataset_row.id)
    monkeypatch.setattr(Path, "rename", real_rename)
    assert [p.read_bytes() for p in files] == before
    with services.db.read() as session:
        assert session.get(DatasetRow, dataset_row.id) is not None
    assert len(services.datasets.load(dataset_row.id)) == dataset_row.n_samples


def test_models_with_runs_or_busy_jobs_are_kept_and_runs_delete(client, services, model_id):
    run = _live_run(services, model_id)
    (trace_file,) = _files(services, run.trace_artifact_id)
    response = client.delete(f"/api/models/{model_id}")
    assert response.status_code == 409 and response.json()["field"] == "model_id"
    assert client.delete(f"/api/runs/{run.id}").status_code == 204
    assert client.get(f"/api/runs/{run.id}").status_code == 404 and not trace_file.exists()
    _busy_job(services, model_id=model_id)
    assert client.delete(f"/api/models/{model_id}").status_code == 409


def test_deleting_a_model_removes_its_file(client, services, model_id):
    with services.db.read() as session:
        from server.db.models import ModelRow

        (model_file,) = _files(services, session.get(ModelRow, model_id).npz_artifact_id)
    assert client.delete(f"/api/models/{model_id}").status_code == 204
    assert client.get(f"/api/models/{model_id}").status_code == 404 and not model_file.exists()


def test_a_queued_run_is_not_deleted(client, services, model_id):
    row, _ = services.runs.start(model_id, "A", 1, seed=0)
    with services.db.write() as session:
        from server.db.models import Run

        session.get(Run, row.id).status = "running"
    response = client.delete(f"/api/runs/{row.id}")
    assert response.status_code == 409 and response.json()["field"] == "run_id"


def test_deriving_drops_episodes_merges_datasets_and_records_what_was_dropped(client, services, dataset_row):
    other = services.datasets.store(synthetic_dataset(per_class=2, seed=5), origin="upload", name="other")
    source = services.datasets.load(dataset_row.id)
    episodes = build(source, "frames").episodes
    drop = [0, 5]
    response = client.post(
        f"/api/datasets/{dataset_row.id}/derive",
        json={"drop_episodes": drop, "merge_with": [other.id], "name": "derived"},
    )
    assert response.status_code == 201, response.text
    derived = response.json()
    dropped_samples = sum(episodes[i].length for i in drop)
    assert derived["n_samples"] == dataset_row.n_samples - dropped_samples + other.n_samples
    assert derived["origin"] == "derived" and derived["name"] == "derived"
    meta = services.datasets.get(derived["id"]).meta["derived_from"]
    assert meta["dataset_id"] == dataset_row.id and meta["merged_with"] == [other.id]
    assert [(d["episode"], d["recording"], d["n_samples"]) for d in meta["dropped_episodes"]] == [
        (i, episodes[i].recording, episodes[i].length) for i in drop
    ]
    kept = services.datasets.load(derived["id"])
    from_source = kept.recording[: dataset_row.n_samples - dropped_samples].tolist()
    assert not {episodes[i].recording for i in drop} & set(from_source)
    assert kept.recording[len(from_source) :].tolist() == services.datasets.load(other.id).recording.tolist()
    lerobot = client.get(f"/api/datasets/{derived['id']}/export", params={"format": "lerobot"})
    assert lerobot.status_code == 200


def test_derive_requests_name_the_bad_field(client, dataset_row):
    for body, field in (
        ({"drop_episodes": [999]}, "drop_episodes"),
        ({"drop_recordings": ["nope"]}, "drop_recordings"),
        ({"merge_with": ["ds_missing"]}, "merge_with"),
        ({"drop_episodes": list(range(18))}, "drop_episodes"),
    ):
        response = client.post(f"/api/datasets/{dataset_row.id}/derive", json=body)
        assert response.status_code in (404, 422), (body, response.text)
        assert response.json()["field"] == field, (body, response.json())

"""Datasets → training job → model (metrics, confusion, download, upload) through the REST API."""

from __future__ import annotations

import base64
import io
import json
import zipfile

import numpy as np
import pyarrow.parquet as pq

from learning.dataset import Dataset
from learning.model_file import load_model_bytes
from tests.server.api_support import synthetic_dataset, wait_http_job


def _upload_dataset(client, dataset: Dataset, tmp_path) -> dict:
    dataset.save(tmp_path / "up")
    body = {
        "npz_base64": base64.b64encode((tmp_path / "up.npz").read_bytes()).decode(),
        "manifest": json.loads((tmp_path / "up.json").read_text()),
        "name": "synthetic A",
    }
    response = client.post("/api/datasets/upload", json=body)
    assert response.status_code == 201, response.text
    return response.json()


def _train(client, dataset_id: str, **extra) -> dict:
    response = client.post("/api/training-jobs", json={"dataset_ids": [dataset_id], "epochs": 5, "seed": 3, **extra})
    assert response.status_code == 202, response.text
    job = wait_http_job(client, response.json()["id"])
    assert job["state"] == "succeeded", job
    return job


def test_upload_train_and_inspect_a_model(client, tmp_path):
    dataset = synthetic_dataset()
    created = _upload_dataset(client, dataset, tmp_path)
    assert created["n_samples"] == len(dataset) and created["origin"] == "upload"
    listing = client.get("/api/datasets").json()
    assert listing["total"] == 1 and listing["items"][0]["id"] == created["id"]

    job = _train(client, created["id"])
    model_id = job["result"]["model_id"]
    model = client.get(f"/api/models/{model_id}").json()
    assert model["dataset_ids"] == [created["id"]] and model["n_prototypes"] == 30
    assert 0.0 <= model["accuracy"] <= 1.0
    confusion = client.get(f"/api/models/{model_id}/confusion").json()
    matrix = np.array(confusion["matrix"])
    assert matrix.shape == (18, 18) and matrix.sum() > 0

    npz = client.get(f"/api/models/{model_id}/download").content
    manifest = client.get(f"/api/models/{model_id}/download", params={"file": "manifest"}).text
    loaded, _ = load_model_bytes(npz, manifest)
    assert loaded.predict(dataset.X[:5]).shape == (5,)

    upload = client.post(
        "/api/models/upload",
        json={"npz_base64": base64.b64encode(npz).decode(), "manifest": json.loads(manifest), "name": "copy"},
    )
    assert upload.status_code == 201, upload.text
    assert client.get("/api/models").json()["total"] == 2


def test_training_with_the_same_seed_is_reproducible(client, tmp_path):
    created = _upload_dataset(client, synthetic_dataset(), tmp_path)
    first = _train(client, created["id"])["result"]["model_id"]
    second = _train(client, created["id"])["result"]["model_id"]
    a = client.get(f"/api/models/{first}/download").content
    b = client.get(f"/api/models/{second}/download").content
    assert a == b


def test_exports_hold_every_sample(client, tmp_path):
    dataset = synthetic_dataset(per_class=4)
    dataset_id = _upload_dataset(client, dataset, tmp_path)["id"]
    parquet = client.get(f"/api/datasets/{dataset_id}/export", params={"format": "parquet"})
    assert parquet.status_code == 200
    table = pq.read_table(io.BytesIO(parquet.content))
    assert table.num_rows == len(dataset) and np.allclose(table.column("Fx_N").to_numpy(), dataset.X[:, 0])
    csv = client.get(f"/api/datasets/{dataset_id}/export", params={"format": "csv"}).text
    assert csv.count("\n") == len(dataset) + 1 and csv.splitlines()[0].startswith('"Fx_N"')
    lerobot = client.get(f"/api/datasets/{dataset_id}/export", params={"format": "lerobot"})
    assert f'filename="{dataset_id}-lerobot.zip"' in lerobot.headers["content-disposition"]
    with zipfile.ZipFile(io.BytesIO(lerobot.content)) as zf:
        names = set(zf.namelist())
        assert {"data/chunk-000/file-000.parquet", "meta/info.json", "meta/stats.json", "meta/tasks.parquet"} <= names
        info = json.loads(zf.read("meta/info.json"))
        assert info["total_frames"] == len(dataset) and info["total_episodes"] == 18 and info["fps"] == 15
        tasks = pq.read_table(io.BytesIO(zf.read("meta/tasks.parquet")))
        assert tasks.column("task_index").to_pylist() == list(range(18))
        frames = pq.read_table(io.BytesIO(zf.read("data/chunk-000/file-000.parquet")))
        assert frames.num_rows == len(dataset)
        stats = json.loads(zf.read("meta/stats.json"))
        assert np.allclose(stats["observation.state"]["mean"], dataset.X.mean(0), atol=1e-4)


def test_uploads_are_validated_and_nothing_is_stored_on_error(client, tmp_path):
    dataset = synthetic_dataset(per_class=2)
    dataset.save(tmp_path / "d")
    manifest = json.loads((tmp_path / "d.json").read_text())
    npz = (tmp_path / "d.npz").read_bytes()
    tampered = bytearray(npz)
    tampered[len(tampered) // 2] ^= 0xFF
    for body in (
        {"npz_base64": "!!!not base64!!!", "manifest": manifest},
        {"npz_base64": base64.b64encode(bytes(tampered)).decode(), "manifest": manifest},
        {"npz_base64": base64.b64encode(npz).decode(), "manifest": {"format": "pickle"}},
    ):
        response = client.post("/api/datasets/upload", json=body)
        assert response.status_code == 422, response.text
        assert response.json()["field"]
        response = client.post("/api/models/upload", json=body)
        assert response.status_code == 422, response.text
    assert client.get("/api/datasets").json()["total"] == 0
    assert client.get("/api/models").json()["total"] == 0


def test_training_parameters_out_of_range_name_the_field(client, tmp_path):
    dataset_id = _upload_dataset(client, synthetic_dataset(per_class=2), tmp_path)["id"]
    for body, field in (
        ({"dataset_ids": [dataset_id], "epochs": 10**6}, "body.epochs"),
        ({"dataset_ids": [dataset_id], "learning_rate": -1}, "body.learning_rate"),
        ({"dataset_ids": [dataset_id], "n_prototypes": 3}, "body.n_prototypes"),
        ({"dataset_ids": []}, "body.dataset_ids"),
    ):
        response = client.post("/api/training-jobs", json=body)
        assert response.status_code == 422 and response.json()["field"] == field, response.text
        assert response.json()["allowed"]
    unknown = client.post("/api/training-jobs", json={"dataset_ids": ["ds_nope"]})
    assert unknown.status_code == 404 and unknown.json()["field"] == "dataset_ids"
    assert client.get("/api/jobs").json()["total"] == 0


def test_generation_job_makes_a_virtual_dataset_for_the_target_line(client, tmp_path):
    source_id = _upload_dataset(client, synthetic_dataset(per_class=10), tmp_path)["id"]
    response = client.post(
        "/api/generation-jobs", json={"source_dataset_id": source_id, "target_line": "B", "n_samples": 180, "seed": 2}
    )
    assert response.status_code == 202, response.text
    job = wait_http_job(client, response.json()["id"])
    assert job["state"] == "succeeded", job
    dataset = client.get(f"/api/datasets/{job['result']['dataset_id']}").json()
    assert dataset["origin"] == "generation" and dataset["n_virtual"] == dataset["n_samples"] == 180
    assert dataset["line_name"] == "B"
    unknown = client.post("/api/generation-jobs", json={"source_dataset_id": source_id, "target_line": "nope"})
    assert unknown.status_code == 422 and unknown.json()["field"] == "target_line"


def test_membership_functions_png_of_a_measured_dataset(services):
    row = services.datasets.store(synthetic_dataset(per_class=10), origin="upload", name="measured")
    png = services.datasets.membership_png(row.id, label=7)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 1000


def test_jobs_are_listed_and_finished_ones_cannot_be_cancelled(client, tmp_path):
    dataset_id = _upload_dataset(client, synthetic_dataset(per_class=3), tmp_path)["id"]
    job = _train(client, dataset_id)
    listing = client.get("/api/jobs", params={"kind": "training", "state": "succeeded"}).json()
    assert listing["total"] == 1 and listing["items"][0]["id"] == job["id"]
    assert job["progress"] == 1.0 and job["finished_at"]
    response = client.post(f"/api/jobs/{job['id']}/cancel")
    assert response.status_code == 409 and response.json()["field"] == "state"
    assert client.get("/api/jobs", params={"state": "bogus"}).status_code == 422

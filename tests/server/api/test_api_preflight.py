"""Inputs a job would refuse at its start are refused at submission: 422 naming the request's field."""

from __future__ import annotations

import base64
import json

import numpy as np

from learning.lvq import LVQClassifier
from learning.model_file import save_model
from tests.server.api.test_api_models import _upload_dataset
from tests.server.api_support import synthetic_dataset


def _refused(response, field: str) -> dict:
    assert response.status_code == 422, response.text
    body = response.json()
    assert body["field"] == field, body
    return body


def test_generation_from_a_dataset_without_line_parameters_names_source_dataset_id(client, tmp_path):
    dataset = synthetic_dataset(per_class=4)
    dataset.meta.pop("line")
    source_id = _upload_dataset(client, dataset, tmp_path)["id"]
    response = client.post(
        "/api/generation-jobs", json={"source_dataset_id": source_id, "target_line": "B", "n_samples": 90}
    )
    _refused(response, "source_dataset_id")
    assert client.get("/api/jobs").json()["total"] == 0


def test_a_study_protocol_too_short_for_the_generator_names_duration_with_the_minimum(client):
    body = {"source": "A", "targets": ["B"], "conditions": [1], "seeds": 1, "protocol": {"duration_s": 0.1}}
    refused = _refused(client.post("/api/studies", json=body), "protocol.duration_s")
    assert refused["allowed"].startswith(">= 0.167 s")


def test_training_on_one_class_names_dataset_ids(client, tmp_path):
    dataset = synthetic_dataset(per_class=2)
    one_class = dataset.subset(dataset.y == 1)
    dataset_id = _upload_dataset(client, one_class, tmp_path)["id"]
    refused = _refused(
        client.post("/api/training-jobs", json={"dataset_ids": [dataset_id], "epochs": 2}), "dataset_ids"
    )
    assert "2 classes" in refused["allowed"]


def test_a_model_with_absurd_prototypes_is_refused_at_upload(client, tmp_path):
    rng = np.random.default_rng(0)
    model = LVQClassifier(n_prototypes=18, max_epochs=1, random_state=0).fit(
        rng.standard_normal((180, 5)), np.repeat(np.arange(1, 19), 10)
    )
    for name in ("sane", "absurd"):
        if name == "absurd":  # finite, so the model file accepts it; every distance to it overflows
            model.prototypes_ = np.full_like(model.prototypes_, 1e308)
        save_model(model, tmp_path / name)
        body = {
            "npz_base64": base64.b64encode((tmp_path / f"{name}.npz").read_bytes()).decode(),
            "manifest": json.loads((tmp_path / f"{name}.json").read_text()),
        }
        response = client.post("/api/models/upload", json=body)
        if name == "sane":
            assert response.status_code == 201, response.text
        else:
            refused = _refused(response, "upload.npz[prototypes]")
            assert "|value| <=" in refused["allowed"] and "full scale" in refused["message"]

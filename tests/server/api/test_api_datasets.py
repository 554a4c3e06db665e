"""``/api/datasets`` and training jobs: the row limit and repeated ids are 422s that store nothing."""

from __future__ import annotations

import pytest

from learning import dataset as dataset_module
from learning.dataset import MAX_SAMPLES
from tests.server.api.state import hostile_dataset_upload, stored_state
from tests.server.api_support import synthetic_dataset


def _refused(client, services, method: str, url: str, **kwargs) -> dict:
    before = stored_state(services)
    response = client.request(method, url, **kwargs)
    assert response.status_code == 422, response.text
    assert stored_state(services) == before, "a refused request changed the stored state"
    return response.json()


def test_an_upload_of_too_many_rows_is_refused_from_its_headers(client, services):
    # Constant columns compress to a few hundred kB: only a row bound refuses this (~100 MB decoded).
    body = hostile_dataset_upload("<U1", MAX_SAMPLES + 1, fill=True)
    assert len(body["npz_base64"]) < 1_500_000
    error = _refused(client, services, "POST", "/api/datasets/upload", json=body)
    assert error["field"].startswith("upload.npz[") and error["allowed"] == f"<= {MAX_SAMPLES} rows"


@pytest.mark.parametrize("merge", ["self", "repeat"])
def test_derive_refuses_repeated_and_own_ids(client, services, merge):
    a = services.datasets.store(synthetic_dataset(), origin="upload").id
    b = services.datasets.store(synthetic_dataset(seed=1), origin="upload").id
    merge_with = [a] if merge == "self" else [b, b]
    error = _refused(client, services, "POST", f"/api/datasets/{a}/derive", json={"merge_with": merge_with})
    assert error["field"].endswith("merge_with")


def test_derive_past_the_row_limit_names_merge_with(client, services, monkeypatch):
    monkeypatch.setattr(dataset_module, "MAX_SAMPLES", 300)
    a = services.datasets.store(synthetic_dataset(per_class=10), origin="upload").id
    b = services.datasets.store(synthetic_dataset(per_class=10, seed=1), origin="upload").id
    error = _refused(client, services, "POST", f"/api/datasets/{a}/derive", json={"merge_with": [b]})
    assert error["field"] == "merge_with" and error["allowed"] == "1..300 samples"


def test_repeated_ids_are_refused_like_a_sweep_refuses_them(client, services):
    a = services.datasets.store(synthetic_dataset(), origin="upload").id
    for url, body, field in (
        ("/api/training-jobs", {"dataset_ids": [a, a]}, "body.dataset_ids"),
        ("/api/datasets", {"recording_ids": ["rec_1", "rec_1"]}, "body.recording_ids"),
        (f"/api/datasets/{a}/derive", {"merge_with": ["ds_x", "ds_x"]}, "body.merge_with"),
    ):
        error = _refused(client, services, "POST", url, json=body)
        assert error["field"] == field and error["allowed"] == "distinct values", (url, error)

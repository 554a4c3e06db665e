"""``GET /api/datasets/{id}/export``: a dataset built from scripted recordings exports its 1 kHz record from
the stored traces, with the commanded action, in every format."""

from __future__ import annotations

import io
import json
import zipfile

import h5py
import numpy as np
import pyarrow.parquet as pq

from learning.model_file import code_version
from sim.protocol import ProbeProtocol
from tests.server.api_support import wait_job


def test_a_recorded_dataset_exports_both_rates_from_its_stored_traces(client, services):
    job = wait_job(services, services.start_recording("A", cases=[7], seed=2, build_dataset=True).id)
    assert job.state.value == "succeeded", job
    dataset_id = job.result["dataset_id"]
    (recording_id,) = job.result["recording_ids"]
    trace = services.recordings.trace(recording_id)

    raw = client.get(f"/api/datasets/{dataset_id}/export", params={"format": "hdf5", "rate": "raw"})
    assert raw.status_code == 200 and f'filename="{dataset_id}-1khz.hdf5"' in raw.headers["content-disposition"]
    with h5py.File(io.BytesIO(raw.content), "r") as f:
        demos = sorted(f["data"], key=lambda n: int(n.split("_")[1]))
        state = np.concatenate([f["data"][d]["obs"]["state"][()] for d in demos])
        takes = [int(f["data"][d].attrs["take"]) for d in demos]
        assert json.loads(f["data"].attrs["env_args"])["env_kwargs"]["dataset_id"] == dataset_id
    assert np.array_equal(state[:, :6], trace["wrench"].astype(np.float32))
    assert takes == sorted(set(trace["take"].astype(int).tolist()))

    frames = client.get(f"/api/datasets/{dataset_id}/export", params={"format": "lerobot"})
    with zipfile.ZipFile(io.BytesIO(frames.content)) as zf:
        episodes = pq.read_table(io.BytesIO(zf.read("meta/episodes/chunk-000/file-000.parquet"))).to_pylist()
        card = zf.read("README.md").decode()
    assert {e["action_source"] for e in episodes} == {"commanded"} and {e["case"] for e in episodes} == {7}
    assert sum(e["length"] for e in episodes) == 300 and '"seeds"' in card

    sidecar = client.get(f"/api/datasets/{dataset_id}/export", params={"format": "csv-metadata"}).json()
    assert sidecar["liveline"]["dataset_id"] == dataset_id and sidecar["liveline"]["line_types"] == ["A"]
    # the takes say how they were recorded: the protocol and the producing code travel into every export
    assert sidecar["liveline"]["protocol_stored"] is True
    assert sidecar["liveline"]["protocol"] == ProbeProtocol().to_dict()
    assert sidecar["liveline"]["producer_code_version"] == code_version()


def test_raw_export_of_a_dataset_without_traces_is_refused_naming_the_rate(client, services):
    from tests.server.api_support import synthetic_dataset

    row = services.datasets.store(synthetic_dataset(per_class=2), origin="upload", name="synthetic")
    response = client.get(f"/api/datasets/{row.id}/export", params={"format": "parquet", "rate": "raw"})
    assert response.status_code == 422 and response.json()["field"] == "rate"

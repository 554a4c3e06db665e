"""The size bounds of a dataset file (rows as well as decoded bytes) and its deflated storage."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from learning import dataset as dataset_module
from learning import safe_npz
from learning.dataset import MAX_SAMPLES, Dataset
from learning.errors import InvalidInputError


def _dataset(n: int) -> Dataset:
    y = np.arange(n) % 18 + 1
    return Dataset.from_arrays(np.ones((n, 5)), y, line="A", recording="r", case=y, meta={"name": "d"})


def _columns(dataset: Dataset) -> dict[str, np.ndarray]:
    return {name: getattr(dataset, name) for name in dataset_module._COLUMNS}


def test_the_row_limit_is_generous_for_every_workflow():
    # The paper's 5 400, a generation job's most (100 000) and 1 000 default recordings (300 000) fit.
    assert MAX_SAMPLES >= 300_000


def test_save_deflates_and_round_trips(tmp_path):
    dataset = _dataset(5400)
    npz_path = dataset.save(tmp_path / "d")
    with zipfile.ZipFile(npz_path) as archive:
        assert {info.compress_type for info in archive.infolist()} == {zipfile.ZIP_DEFLATED}
    assert npz_path.stat().st_size < len(safe_npz.npz_bytes(_columns(dataset))) / 3
    loaded = Dataset.load(npz_path)
    assert len(loaded) == 5400 and np.array_equal(loaded.X, dataset.X) and np.array_equal(loaded.take, dataset.take)


def test_stored_uncompressed_files_still_load(tmp_path):
    dataset = _dataset(50)
    npz_path, _ = safe_npz.write_pair(tmp_path / "old", _columns(dataset), dataset.manifest())  # as before
    with zipfile.ZipFile(npz_path) as archive:
        assert {info.compress_type for info in archive.infolist()} == {zipfile.ZIP_STORED}
    assert np.array_equal(Dataset.load(npz_path).y, dataset.y)


def test_a_file_of_too_many_rows_is_refused_from_its_header():
    n = MAX_SAMPLES + 1
    buf = io.BytesIO()
    # A header only: the data is never read.
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as archive, archive.open("y.npy", "w") as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<i8", "fortran_order": False, "shape": (n,)})
    with pytest.raises(InvalidInputError) as caught:
        safe_npz.read_npz(buf.getvalue(), required={"y"}, max_rows=MAX_SAMPLES)
    assert caught.value.field == "npz[y]" and caught.value.allowed == f"<= {MAX_SAMPLES} rows"


def test_from_bytes_applies_the_row_limit(monkeypatch):
    data = _dataset(40)
    npz = safe_npz.npz_bytes(_columns(data), compress=True)
    manifest = dict(data.manifest(), npz_sha256=safe_npz.sha256_hex(npz))
    assert len(Dataset.from_bytes(npz, json.dumps(manifest))) == 40
    monkeypatch.setattr(dataset_module, "MAX_SAMPLES", 39)
    with pytest.raises(InvalidInputError) as caught:
        Dataset.from_bytes(npz, json.dumps(manifest))
    assert caught.value.allowed == "<= 39 rows"


def test_save_refuses_what_load_would_refuse_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(dataset_module, "MAX_SAMPLES", 10)
    with pytest.raises(InvalidInputError) as caught:
        _dataset(11).save(tmp_path / "big")
    assert caught.value.field == "dataset" and caught.value.allowed == "1..10 samples"
    assert list(tmp_path.iterdir()) == []


def test_save_refuses_more_decoded_bytes_than_load_reads(tmp_path, monkeypatch):
    monkeypatch.setattr(safe_npz, "MAX_ARRAY_BYTES", 1000)
    with pytest.raises(InvalidInputError) as caught:
        _dataset(20).save(tmp_path / "wide")
    assert caught.value.field == "dataset" and caught.value.allowed == "<= 1000 bytes in all"
    assert list(tmp_path.iterdir()) == []

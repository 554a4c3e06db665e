"""``liveline export``: a dataset ``.npz`` file or a dataset id in the server's database, every format."""

from __future__ import annotations

import json

import h5py
import pyarrow.parquet as pq
import pytest

from server.cli import main
from server.exports import build
from tests.server.api_support import synthetic_dataset
from tests.server.exports_probe import short_probe


@pytest.mark.parametrize("fmt", ["lerobot", "parquet", "csv", "hdf5"])
def test_export_of_a_probe_file_in_every_format(fmt, tmp_path, capsys):
    dataset = short_probe().dataset
    source = dataset.save(tmp_path / "probe")
    out = tmp_path / "out"
    assert main(["export", str(source), "--format", fmt, "--out", str(out), "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    table = build(dataset, "frames")
    assert summary["frames"] == len(dataset) and summary["episodes"] == len(table.episodes)
    if fmt == "lerobot":
        info = json.loads((out / "meta/info.json").read_text())
        assert info["total_frames"] == len(dataset) and info["codebase_version"] == "v3.0"
    elif fmt == "parquet":
        assert pq.read_table(out / "probe.parquet").num_rows == len(dataset)
    elif fmt == "csv":
        assert (out / "probe.csv-metadata.json").exists()
        assert (out / "probe.csv").read_text().count("\n") == len(dataset) + 1
    else:
        with h5py.File(out / "probe.hdf5") as f:
            assert f["data"].attrs["total"] == len(dataset) and len(f["data"]) == len(table.episodes)


def test_export_of_a_stored_dataset_by_id(services, settings, tmp_path, monkeypatch, capsys):
    row = services.datasets.store(synthetic_dataset(per_class=3), origin="upload", name="synthetic")
    monkeypatch.setenv("LIVELINE_DATA_DIR", str(settings.data_dir))
    monkeypatch.setenv("LIVELINE_DATABASE_URL", settings.database_url)
    out = tmp_path / "out"
    assert main(["export", row.id, "--format", "parquet", "--out", str(out), "--quiet"]) == 0
    assert f"{3 * 18} frames in 18 episodes" in capsys.readouterr().out
    assert pq.read_table(out / f"{row.id}.parquet").num_rows == 3 * 18


def test_errors_name_the_field(tmp_path, capsys):
    source = short_probe().dataset.save(tmp_path / "probe")
    assert main(["export", str(source), "--format", "hdf5", "--rate", "raw", "--out", str(tmp_path / "o")]) == 2
    assert "rate" in capsys.readouterr().err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    assert main(["export", str(source), "--format", "lerobot", "--out", str(tmp_path / "full"), "--quiet"]) == 2
    assert "out" in capsys.readouterr().err

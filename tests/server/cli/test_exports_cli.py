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


@pytest.fixture
def fresh_dir(tmp_path, monkeypatch):
    """A current directory with no store in it, and no LIVELINE_* setting pointing at one."""
    monkeypatch.chdir(tmp_path)
    for name in ("LIVELINE_DATA_DIR", "LIVELINE_DATABASE_URL"):
        monkeypatch.delenv(name, raising=False)
    return tmp_path


@pytest.mark.parametrize("name", ["typo", "a.npx", "a", "missing.npz"])
def test_an_unknown_dataset_in_a_fresh_directory_is_one_error_and_creates_nothing(fresh_dir, name, capsys):
    assert main(["export", name, "--format", "csv", "--out", "t1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"no such dataset file or dataset id {name!r}" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert list(fresh_dir.iterdir()) == [], "a read-only command created files"


def test_a_store_that_was_never_migrated_is_not_migrated_by_export(fresh_dir, capsys):
    (fresh_dir / "data" / "artifacts").mkdir(parents=True)
    (fresh_dir / "data" / "liveline.sqlite3").write_bytes(b"")
    assert main(["export", "typo", "--format", "csv", "--out", "t1", "--quiet"]) == 2
    assert "no such dataset file or dataset id 'typo'" in capsys.readouterr().err
    assert (fresh_dir / "data" / "liveline.sqlite3").read_bytes() == b"", "export must not create tables"
    assert sorted(p.name for p in fresh_dir.iterdir()) == ["data"]


def test_an_unknown_id_in_a_migrated_store_gets_the_same_error(services, settings, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LIVELINE_DATA_DIR", str(settings.data_dir))
    monkeypatch.setenv("LIVELINE_DATABASE_URL", settings.database_url)
    assert main(["export", "typo", "--format", "csv", "--out", str(tmp_path / "t1"), "--quiet"]) == 2
    assert "no such dataset file or dataset id 'typo'" in capsys.readouterr().err


def test_a_base_name_finds_its_npz(tmp_path, monkeypatch, capsys):
    short_probe().dataset.save(tmp_path / "probe")
    monkeypatch.chdir(tmp_path)
    assert main(["export", "probe", "--format", "csv", "--out", "o", "--quiet"]) == 0
    assert (tmp_path / "o" / "probe.csv").exists()


@pytest.mark.parametrize(
    ("out", "words"),
    [
        ("afile", "exists and is not a directory"),
        ("afile/sub", "is not a directory, so"),
        ("/proc/liveline-nope/x", "cannot be created"),
    ],
)
def test_an_unusable_out_is_refused_before_loading(tmp_path, monkeypatch, capsys, out, words):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("keep")
    # The dataset does not exist either: --out is checked first, so its error is the one printed.
    assert main(["export", "nothing.npz", "--format", "csv", "--out", out, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "out:" in err and words in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "afile").read_text() == "keep"

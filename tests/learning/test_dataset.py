"""Dataset: construction checks, immutability, atomic save/load round trip, load validation, concat, takes."""

import io
import json
import os

import numpy as np
import pytest

from learning import safe_npz
from learning.dataset import NO_TAKE, Dataset
from learning.errors import InvalidInputError


def make(n=36, seed=0, line="A", source="measured"):
    rng = np.random.default_rng(seed)
    y = np.tile(np.arange(1, 19), n // 18 + 1)[:n]
    return Dataset.from_arrays(
        rng.normal(size=(n, 5)),
        y,
        line=line,
        recording=[f"{line}-case{k:02d}" for k in y],
        case=y if source == "measured" else 0,
        time_s=np.arange(n) / 15.0,
        source=source,
        flagged=np.arange(n) % 7 == 0,
        take=np.arange(n) // 6 % 3 if source == "measured" else NO_TAKE,
        meta={"name": f"probe-{line}", "seed": seed, "line": {"outer_diameter_mm": 12.5}},
    )


def test_columns_have_the_contract_dtypes_and_are_read_only():
    d = make()
    assert len(d) == 36
    assert d.X.dtype == np.float64 and d.X.shape == (36, 5)
    assert d.y.dtype == np.int64 and d.case.dtype == np.int64
    assert d.line.dtype.kind == d.recording.dtype.kind == d.source.dtype.kind == "U"
    assert d.time_s.dtype == np.float64 and d.flagged.dtype == np.bool_
    for name in ("X", "y", "line", "case", "recording", "time_s", "source", "flagged", "take"):
        with pytest.raises(ValueError):
            getattr(d, name)[0] = getattr(d, name)[1]
    with pytest.raises(AttributeError):
        d.X = np.zeros((36, 5))


def test_construction_copies_caller_arrays():
    X = np.zeros((18, 5))
    d = Dataset.from_arrays(X, np.arange(1, 19), line="A", recording="r")
    X[0, 0] = 99.0
    assert d.X[0, 0] == 0.0
    meta = {"a": [1]}
    d2 = Dataset.from_arrays(X, np.arange(1, 19), line="A", recording="r", meta=meta)
    meta["a"].append(2)
    assert d2.meta == {"a": [1]}


def test_save_load_round_trip_is_exact(tmp_path):
    d = make()
    path = d.save(tmp_path / "probe")
    assert path == tmp_path / "probe.npz" and (tmp_path / "probe.json").is_file()
    for spec in (tmp_path / "probe", tmp_path / "probe.npz", tmp_path / "probe.json"):
        back = Dataset.load(spec)
        for name in ("X", "y", "line", "case", "recording", "time_s", "source", "flagged", "take"):
            assert np.array_equal(getattr(back, name), getattr(d, name)), name
        assert back.meta == d.meta
    assert sorted(p.name for p in tmp_path.iterdir()) == ["probe.json", "probe.npz"]  # no temp files left


def test_manifest_counts_per_class(tmp_path):
    d = make(n=40)
    d.save(tmp_path / "x")
    manifest = json.loads((tmp_path / "x.json").read_text())
    assert manifest["n_samples"] == 40
    assert manifest["counts_per_class"]["1"] == 3 and manifest["counts_per_class"]["18"] == 2
    assert sum(manifest["counts_per_class"].values()) == 40
    assert manifest["feature_names"] == ["Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "Mz_Nm"]
    assert manifest["npz_sha256"] == safe_npz.sha256_hex((tmp_path / "x.npz").read_bytes())


def test_save_replaces_atomically_and_cleans_up_on_failure(tmp_path, monkeypatch):
    make(seed=1).save(tmp_path / "d")
    before = (tmp_path / "d.npz").read_bytes()

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        make(seed=2).save(tmp_path / "d")
    monkeypatch.undo()
    assert (tmp_path / "d.npz").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json", "d.npz"]


def test_concat_keeps_order_and_records_parts():
    a, b = make(n=18, line="A"), make(n=18, seed=3, line="B", source="virtual")
    c = Dataset.concat([a, b])
    assert len(c) == 36
    assert np.array_equal(c.X[:18], a.X) and np.array_equal(c.X[18:], b.X)
    assert c.line.tolist() == ["A"] * 18 + ["B"] * 18
    assert c.meta == {"concat_of": [a.meta, b.meta]}
    assert Dataset.concat([a], meta={"name": "m"}).meta == {"name": "m"}
    with pytest.raises(InvalidInputError, match="datasets"):
        Dataset.concat([])


def test_class_counts_and_subset():
    d = make(n=40)
    assert d.class_counts()[1] == 3 and sum(d.class_counts().values()) == 40
    s = d.subset(d.y == 3)
    assert len(s) == 3 and set(s.y.tolist()) == {3}
    assert "n=40" in repr(d)


@pytest.mark.parametrize(
    "change, field",
    [
        ({"X": np.zeros((18, 4))}, "X"),
        ({"X": np.full((18, 5), np.inf)}, "X"),
        ({"y": np.full(18, 19)}, "y"),
        ({"y": np.array(["a"] * 18)}, "y"),
        ({"y": np.arange(1, 18)}, "y"),
        ({"case": np.full(18, 19)}, "case"),
        ({"source": np.array(["guessed"] * 18)}, "source"),
        ({"line": np.arange(18)}, "line"),
        ({"flagged": np.zeros(18)}, "flagged"),
        ({"time_s": np.full(18, np.nan)}, "time_s"),
        ({"meta": {"bad": object()}}, "meta"),
        ({"take": np.full(18, -2)}, "take"),
        ({"take": np.full(18, 0.5)}, "take"),
        ({"take": np.zeros(17)}, "take"),
    ],
)
def test_bad_columns_name_the_field(change, field):
    columns = {
        "X": np.zeros((18, 5)),
        "y": np.arange(1, 19),
        "line": np.array(["A"] * 18),
        "case": np.arange(1, 19),
        "recording": np.array(["r"] * 18),
        "time_s": np.zeros(18),
        "source": np.array(["measured"] * 18),
        "flagged": np.zeros(18, dtype=bool),
        "meta": {},
    }
    columns.update(change)
    with pytest.raises(InvalidInputError) as info:
        Dataset(**columns)
    assert info.value.field == field


def _rewrite(tmp_path, mutate_arrays=None, mutate_manifest=None, fix_checksum=True):
    """Save a dataset, then corrupt its npz and/or manifest; return the base path."""
    make().save(tmp_path / "d")
    data = (tmp_path / "d.npz").read_bytes()
    manifest = json.loads((tmp_path / "d.json").read_text())
    if mutate_arrays:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        mutate_arrays(arrays)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        data = buf.getvalue()
        (tmp_path / "d.npz").write_bytes(data)
    if fix_checksum:
        manifest["npz_sha256"] = safe_npz.sha256_hex(data)
    if mutate_manifest:
        mutate_manifest(manifest)
    (tmp_path / "d.json").write_text(json.dumps(manifest))
    return tmp_path / "d"


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda a: a.update(X=a["X"].astype(np.float32)), "npz[X]"),
        (lambda a: a.update(X=a["X"][:, :4]), "npz[X]"),
        (lambda a: a.update(y=a["y"][:-1]), "npz[y]"),
        (lambda a: a.update(y=np.full_like(a["y"], 40)), "npz[y]"),
        (lambda a: a.update(X=np.where(a["X"] > 0, np.nan, a["X"])), "npz[X]"),
        (lambda a: a.pop("recording"), "npz[recording]"),
        (lambda a: a.update(extra=np.zeros(3)), "npz[extra]"),
        (lambda a: a.update(line=np.array([b"A"] * len(a["line"]))), "npz[line]"),
        (lambda a: a.update(source=np.array(["other"] * len(a["source"]))), "npz[source]"),
        (lambda a: a.update(flagged=a["flagged"].astype(np.int64)), "npz[flagged]"),
        (lambda a: a.pop("take"), "npz[take]"),  # required in format 2
        (lambda a: a.update(take=a["take"].astype(np.float64)), "npz[take]"),
    ],
)
def test_load_rejects_malformed_npz_naming_the_entry(tmp_path, mutate, field):
    with pytest.raises(InvalidInputError) as info:
        Dataset.load(_rewrite(tmp_path, mutate_arrays=mutate))
    assert info.value.field == field


def test_load_rejects_object_arrays_without_unpickling(tmp_path):
    def add_object(a):
        a["line"] = np.array([{"x": 1}] * len(a["line"]), dtype=object)

    base = tmp_path / "d"
    make().save(base)
    with np.load(tmp_path / "d.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    add_object(arrays)
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=True, **arrays)
    (tmp_path / "d.npz").write_bytes(buf.getvalue())
    manifest = json.loads((tmp_path / "d.json").read_text())
    manifest["npz_sha256"] = safe_npz.sha256_hex(buf.getvalue())
    (tmp_path / "d.json").write_text(json.dumps(manifest))
    with pytest.raises(InvalidInputError, match="pickle") as info:
        Dataset.load(base)
    assert info.value.field == "npz[line]"


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda m: m.update(format="other"), "manifest.format"),
        (lambda m: m.update(format_version=99), "manifest.format_version"),
        (lambda m: m.update(n_samples=3), "manifest.n_samples"),
        (lambda m: m.update(npz_sha256="0" * 64), "npz"),
        (lambda m: m.pop("npz_sha256"), "manifest.npz_sha256"),
    ],
)
def test_load_rejects_bad_manifest(tmp_path, mutate, field):
    with pytest.raises(InvalidInputError) as info:
        Dataset.load(_rewrite(tmp_path, mutate_manifest=mutate))
    assert info.value.field == field


def test_load_rejects_garbage_and_missing_files(tmp_path):
    make().save(tmp_path / "d")
    (tmp_path / "d.json").write_text("{not json")
    with pytest.raises(InvalidInputError) as info:
        Dataset.load(tmp_path / "d")
    assert info.value.field == "manifest"
    with pytest.raises(InvalidInputError) as info:
        Dataset.load(tmp_path / "missing")
    assert info.value.field == "manifest"
    with pytest.raises(InvalidInputError) as info:
        Dataset.from_bytes(
            b"not a zip",
            json.dumps(
                {"format": "liveline-dataset", "format_version": 1, "npz_sha256": safe_npz.sha256_hex(b"not a zip")}
            ),
        )
    assert info.value.field == "npz"


def test_take_defaults_to_not_recorded_and_groups_follow_recording_and_take():
    d = Dataset.from_arrays(np.zeros((18, 5)), np.arange(1, 19), line="A", recording="r")
    assert d.take.dtype == np.int64 and np.all(d.take == NO_TAKE)
    assert np.all(d.take_groups() == 0)  # one recording, takes unknown: one group
    with pytest.raises(ValueError):
        d.take[0] = 3
    d = Dataset.from_arrays(
        np.zeros((6, 5)),
        np.ones(6, dtype=int),
        line="A",
        recording=["b", "b", "a", "a", "b", "a"],
        take=[0, 1, 0, 0, 0, 1],
    )
    # Take 0 of "b" and take 0 of "a" are different takes; ids follow first appearance.
    assert d.take_groups().tolist() == [0, 1, 2, 2, 0, 3]
    assert d.subset(np.array([5, 0])).take.tolist() == [1, 0]
    assert Dataset.concat([d, d]).take.tolist() == d.take.tolist() * 2


def test_format_1_files_load_with_takes_not_recorded(tmp_path):
    def drop_take(arrays):
        arrays.pop("take")

    base = _rewrite(tmp_path, mutate_arrays=drop_take, mutate_manifest=lambda m: m.update(format_version=1))
    back = Dataset.load(base)
    assert np.all(back.take == NO_TAKE) and np.array_equal(back.X, make().X)
    # A format-1 manifest over a format-2 npz is an unexpected entry, not silently accepted.
    (tmp_path / "x").mkdir()
    base = _rewrite(tmp_path / "x", mutate_manifest=lambda m: m.update(format_version=1))
    with pytest.raises(InvalidInputError) as info:
        Dataset.load(base)
    assert info.value.field == "npz[take]"

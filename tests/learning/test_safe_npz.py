"""Hostile ``.npz`` files and manifests: refused by their headers before anything large is allocated."""

import io
import json
import struct
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learning import LVQClassifier, load_model_bytes, safe_npz, save_model
from learning.errors import InvalidInputError


def _npy_header_only(dtype: str, shape: tuple[int, ...]) -> bytes:
    """A version 1.0 ``.npy`` header that promises ``shape`` of ``dtype`` and carries no data."""
    header = repr({"descr": dtype, "fortran_order": False, "shape": shape}).encode("latin1")
    header += b" " * (63 - (len(header) + 10) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buf.getvalue()


def test_huge_text_items_are_refused_from_the_header():
    # 16 items of 536 870 911 characters would be 32 GiB; the archive is a few hundred bytes.
    data = _zip({"line.npy": _npy_header_only("<U536870911", (16,))})
    assert len(data) < 4096
    with pytest.raises(InvalidInputError) as info:
        safe_npz.read_npz(data, required={"line"})
    assert info.value.field == "npz[line]" and "128" in info.value.allowed


def test_bytes_are_bounded_by_item_size_times_count_not_elements():
    # Few elements (10) but 20 MB each: an element cap alone lets this through.
    data = _zip({"x.npy": _npy_header_only("<U5000000", (10,))})
    with pytest.raises(InvalidInputError) as info:
        safe_npz.read_npz(data, required={"x"}, max_str_chars=10_000_000, max_bytes=64 * 1024 * 1024)
    assert info.value.field == "npz[x]" and "bytes" in info.value.allowed


def test_total_bytes_over_all_members_are_bounded():
    members = {f"{k}.npy": _npy_header_only("<f8", (1_000_000,)) for k in "abc"}  # 8 MB each
    with pytest.raises(InvalidInputError) as info:
        safe_npz.read_npz(_zip(members), required=set("abc"), max_bytes=20_000_000)
    assert info.value.field == "npz[c]" and info.value.allowed == "<= 20000000 bytes in all"


def test_shape_product_cannot_overflow_int64():
    data = _zip({"x.npy": _npy_header_only("<f8", (2**40, 2**40))})
    with pytest.raises(InvalidInputError, match="too large"):
        safe_npz.read_npz(data, required={"x"})


def test_header_promising_more_than_the_data_is_a_read_error():
    data = _zip({"x.npy": _npy_header_only("<f8", (1000,)) + b"\0" * 80})
    with pytest.raises(InvalidInputError) as info:
        safe_npz.read_npz(data, required={"x"})
    assert info.value.field == "npz[x]" and "cannot be read" in str(info.value)


def test_memory_error_never_escapes(monkeypatch):
    data = safe_npz.npz_bytes({"x": np.zeros(4)})

    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(np.lib.format, "read_array", no_memory)
    with pytest.raises(InvalidInputError) as info:
        safe_npz.read_npz(data, required={"x"})
    assert info.value.field == "npz[x]"


@settings(max_examples=50, deadline=None)
@given(
    kind=st.sampled_from(["<f8", "<i8", "|b1", "<U7", "<c16"]),
    shape=st.lists(st.integers(0, 40), min_size=0, max_size=3).map(tuple),
)
def test_arrays_within_the_bounds_round_trip(kind, shape):
    arr = np.zeros(shape, dtype=kind)
    out = safe_npz.read_npz(safe_npz.npz_bytes({"a": arr}), required={"a"})["a"]
    assert out.dtype == arr.dtype and out.shape == arr.shape


@settings(max_examples=50, deadline=None)
@given(itemsize=st.integers(1, 10**9), count=st.integers(1, 10**6))
def test_declared_bytes_decide_refusal(itemsize, count):
    data = _zip({"a.npy": _npy_header_only(f"|S{itemsize}", (count,))})
    limit = 50_000_000
    if itemsize * count > limit:
        with pytest.raises(InvalidInputError, match="bytes"):
            safe_npz.read_npz(data, required={"a"}, max_bytes=limit)
    else:
        with pytest.raises(InvalidInputError, match="cannot be read"):  # the promised data is absent
            safe_npz.read_npz(data, required={"a"}, max_bytes=limit)


@pytest.mark.parametrize("where", ["meta", "key", "list"])
def test_lone_surrogates_in_a_manifest_are_refused(where):
    body = {"meta": "\ud800", "key": {"\udfff": 1}, "list": {"a": [1, "x\ud800"]}}[where]
    text = json.dumps({"format": "f", "format_version": 1, "x": body})  # ensure_ascii keeps it as an escape
    with pytest.raises(InvalidInputError) as info:
        safe_npz.parse_manifest(text, kind="f", versions=(1,))
    assert info.value.field.startswith("manifest.x") and info.value.allowed == "valid Unicode text"


@pytest.fixture(scope="module")
def model_pair(tmp_path_factory):
    rng = np.random.default_rng(0)
    y = np.repeat(np.arange(1, 19), 4)
    X = rng.normal(size=(len(y), 5)) + y[:, None]
    model = LVQClassifier(random_state=0, max_epochs=2).fit(X, y)
    path = save_model(model, tmp_path_factory.mktemp("m") / "m")
    return path.read_bytes(), json.loads(path.with_suffix(".json").read_text())


@pytest.mark.parametrize(
    ("metrics", "field"),
    [
        ({"confusion": "abc"}, "manifest.metrics.confusion"),
        ({"confusion": [[1, 2], [3, 4]]}, "manifest.metrics.confusion"),
        ({"confusion": [[-1] * 18] * 18}, "manifest.metrics.confusion"),
        ({"per_class_recall": "zz"}, "manifest.metrics.per_class_recall"),
        ({"per_class_recall": [2.0] * 18}, "manifest.metrics.per_class_recall"),
        ({"accuracy": 2.0}, "manifest.metrics.accuracy"),
        ({"accuracy": True}, "manifest.metrics.accuracy"),
        ("abc", "manifest.metrics"),
    ],
)
def test_metrics_the_api_serves_are_validated_at_load(model_pair, metrics, field):
    npz, manifest = model_pair
    with pytest.raises(InvalidInputError) as info:
        load_model_bytes(npz, json.dumps(dict(manifest, metrics=metrics)))
    assert info.value.field == field


def test_valid_metrics_load(model_pair):
    npz, manifest = model_pair
    metrics = {"accuracy": 0.5, "confusion": [[1] * 18] * 18, "per_class_recall": [None] + [0.5] * 17}
    _, loaded = load_model_bytes(npz, json.dumps(dict(manifest, metrics=metrics)))
    assert loaded["metrics"] == metrics


def test_prototypes_must_match_the_cell_features(model_pair):
    _, manifest = model_pair
    rng = np.random.default_rng(1)
    y = np.repeat(np.arange(1, 19), 3)
    model = LVQClassifier(random_state=0, max_epochs=1, n_prototypes=18).fit(rng.normal(size=(len(y), 3)), y)
    arrays = {
        "prototypes": model.prototypes_,
        "prototype_class_index": np.arange(18, dtype=np.int64),
        "classes": np.arange(1, 19, dtype=np.int64),
    }
    data = safe_npz.npz_bytes(arrays)
    params = dict(manifest["parameters"], n_prototypes=18)
    text = json.dumps(
        dict(manifest, parameters=params, n_prototypes=18, n_features=3, npz_sha256=safe_npz.sha256_hex(data))
    )
    with pytest.raises(InvalidInputError) as info:
        load_model_bytes(data, text)
    assert info.value.field == "npz[prototypes]" and info.value.allowed == "(S1, 5)"
    loaded, _ = load_model_bytes(data, text, n_features=None)
    assert loaded.prototypes_.shape == (18, 3)


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_get_the_mode_open_would_give(tmp_path, umask, mode):
    import os

    before = os.umask(umask)
    try:
        path = tmp_path / f"f{umask:o}.bin"
        safe_npz.atomic_write_bytes(path, b"data")
    finally:
        os.umask(before)
    assert path.stat().st_mode & 0o777 == mode and path.read_bytes() == b"data"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temp file left

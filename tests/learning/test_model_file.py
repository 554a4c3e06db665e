"""Model files: exact round trip, manifest content, checksum, and refusal of every malformed entry."""

import io
import json

import numpy as np
import pytest

from learning import LVQClassifier, load_model, load_model_bytes, safe_npz, save_model
from learning.errors import InvalidInputError


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    y = np.repeat(np.arange(1, 19), 10)
    X = rng.normal(size=(180, 5)) + y[:, None] * np.array([1.0, -0.5, 0.2, 0.05, 0.01])
    return X, y


@pytest.fixture(scope="module", params=[False, True], ids=["raw", "standardized"])
def model(request, data):
    X, y = data
    return LVQClassifier(random_state=3, max_epochs=5, standardize=request.param).fit(X, y)


def test_round_trip_predicts_identically(tmp_path, model, data):
    X, _ = data
    path = save_model(
        model,
        tmp_path / "m",
        metrics={"accuracy": np.float64(0.9), "confusion": np.eye(18, dtype=int)},
        provenance={"datasets": ["probe-A"], "seed": 3},
    )
    assert path == tmp_path / "m.npz"
    loaded, manifest = load_model(tmp_path / "m.json")
    assert np.array_equal(loaded.prototypes_, model.prototypes_)
    assert np.array_equal(loaded.prototype_classes_, model.prototype_classes_)
    assert np.array_equal(loaded.W2_, model.W2_) and np.array_equal(loaded.classes_, model.classes_)
    assert np.array_equal(loaded.predict(X), model.predict(X))
    assert [loaded.predict_one(x) for x in X[:20]] == model.predict(X[:20]).tolist()
    assert loaded.get_params() == model.get_params()
    assert manifest["metrics"] == {"accuracy": 0.9, "confusion": np.eye(18, dtype=int).tolist()}
    assert manifest["provenance"] == {"datasets": ["probe-A"], "seed": 3}
    if model.standardize:
        assert np.array_equal(loaded.mean_, model.mean_) and np.array_equal(loaded.scale_, model.scale_)
        assert manifest["normalization"]["kind"] == "standardize"
    else:
        assert not hasattr(loaded, "mean_") and manifest["normalization"] == {"kind": "none"}


def test_manifest_has_the_documented_fields(tmp_path, model):
    save_model(model, tmp_path / "m")
    manifest = json.loads((tmp_path / "m.json").read_text())
    for key in (
        "format",
        "format_version",
        "parameters",
        "classes",
        "normalization",
        "metrics",
        "provenance",
        "code_version",
        "npz_sha256",
        "created_utc",
    ):
        assert key in manifest
    assert manifest["classes"] == list(range(1, 19))
    assert manifest["npz_sha256"] == safe_npz.sha256_hex((tmp_path / "m.npz").read_bytes())
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)


def test_nan_metrics_become_null(tmp_path, model):
    save_model(model, tmp_path / "m", metrics={"per_class_recall": np.array([np.nan] + [1.0] * 17)})
    _, manifest = load_model(tmp_path / "m")
    assert manifest["metrics"]["per_class_recall"] == [None] + [1.0] * 17


def test_load_model_bytes_is_the_upload_path(tmp_path, model):
    save_model(model, tmp_path / "m")
    loaded, _ = load_model_bytes((tmp_path / "m.npz").read_bytes(), (tmp_path / "m.json").read_text())
    assert np.array_equal(loaded.prototypes_, model.prototypes_)


def test_refuses_unfitted_or_non_codec_models(tmp_path):
    with pytest.raises(InvalidInputError, match="fitted"):
        save_model(LVQClassifier(), tmp_path / "m")
    other = LVQClassifier(n_prototypes=2, max_epochs=1).fit(np.array([[0.0], [1.0]]), [0, 1])
    with pytest.raises(InvalidInputError) as info:
        save_model(other, tmp_path / "m")
    assert info.value.field == "model.classes_"


def _pair(tmp_path, model):
    save_model(model, tmp_path / "m")
    data = (tmp_path / "m.npz").read_bytes()
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return arrays, json.loads((tmp_path / "m.json").read_text())


def _load(arrays, manifest, *, pickle=False, fix_checksum=True):
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=pickle, **arrays)
    data = buf.getvalue()
    if fix_checksum:
        manifest["npz_sha256"] = safe_npz.sha256_hex(data)
    return load_model_bytes(data, json.dumps(manifest))


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda a, m: a.update(prototypes=a["prototypes"].astype(np.float32)), "npz[prototypes]"),
        (lambda a, m: a.update(prototypes=a["prototypes"][:, :, None]), "npz[prototypes]"),
        (lambda a, m: a["prototypes"].__setitem__((0, 0), np.inf), "npz[prototypes]"),
        (lambda a, m: a.pop("classes"), "npz[classes]"),
        (lambda a, m: a.update(classes=a["classes"] + 5), "npz[classes]"),
        (lambda a, m: a.update(classes=a["classes"][::-1].copy()), "npz[classes]"),
        (lambda a, m: a.update(prototype_class_index=a["prototype_class_index"] + 40), "npz[prototype_class_index]"),
        (lambda a, m: a.update(prototype_class_index=np.zeros(30, np.int64)), "npz[prototype_class_index]"),
        (lambda a, m: a.update(prototype_class_index=a["prototype_class_index"][:-1]), "npz[prototype_class_index]"),
        (lambda a, m: a.update(code=np.zeros(1)), "npz[code]"),
        (lambda a, m: a.update(mean=np.zeros(5)), "npz[mean]"),
        (lambda a, m: m.update(format="liveline-dataset"), "manifest.format"),
        (lambda a, m: m.update(format_version=2), "manifest.format_version"),
        (lambda a, m: m.update(classes=[1, 2]), "manifest.classes"),
        (lambda a, m: m["parameters"].update(evil="os.system"), "manifest.parameters.evil"),
        (lambda a, m: m["parameters"].update(learning_rate=-1), "manifest.parameters.learning_rate"),
        (lambda a, m: m["parameters"].update(n_prototypes=31), "manifest.parameters.n_prototypes"),
        (lambda a, m: m.update(parameters=[1]), "manifest.parameters"),
        (lambda a, m: m["parameters"].update(class_shares=["a"] * 18), "manifest.parameters.class_shares"),
        (lambda a, m: m["parameters"].update(class_shares=[1.0] * 17), "manifest.parameters.class_shares"),
        (lambda a, m: m.update(normalization={"kind": "whiten"}), "manifest.normalization.kind"),
        (lambda a, m: m.update(normalization={"kind": "standardize"}), "manifest.normalization.kind"),
    ],
)
def test_malformed_raw_model_names_the_entry(tmp_path, data, mutate, field):
    X, y = data
    arrays, manifest = _pair(tmp_path, LVQClassifier(random_state=0, max_epochs=1).fit(X, y))
    mutate(arrays, manifest)
    with pytest.raises(InvalidInputError) as info:
        _load(arrays, manifest)
    assert info.value.field == field


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda a, m: a.pop("scale"), "npz[scale]"),
        (lambda a, m: a.update(scale=-a["scale"]), "manifest.normalization.scale"),
        (
            lambda a, m: (a.update(scale=-a["scale"]), m["normalization"].update(scale=a["scale"].tolist())),
            "npz[scale]",
        ),
        (lambda a, m: a.update(mean=a["mean"][:3]), "npz[mean]"),
        (lambda a, m: m["normalization"].update(mean=[0.0] * 5), "manifest.normalization.mean"),
        (lambda a, m: m["normalization"].update(mean=["x"] * 5), "manifest.normalization.mean"),
    ],
)
def test_malformed_standardized_model_names_the_entry(tmp_path, data, mutate, field):
    X, y = data
    arrays, manifest = _pair(tmp_path, LVQClassifier(random_state=0, max_epochs=1, standardize=True).fit(X, y))
    mutate(arrays, manifest)
    with pytest.raises(InvalidInputError) as info:
        _load(arrays, manifest)
    assert info.value.field == field


def test_checksum_and_pickle_and_garbage_are_refused(tmp_path, data):
    X, y = data
    arrays, manifest = _pair(tmp_path, LVQClassifier(random_state=0, max_epochs=1).fit(X, y))
    with pytest.raises(InvalidInputError) as info:
        _load(dict(arrays, prototypes=arrays["prototypes"] + 1), dict(manifest), fix_checksum=False)
    assert info.value.field == "npz" and "sha256" in str(info.value)
    with pytest.raises(InvalidInputError, match="pickle") as info:
        _load(dict(arrays, classes=np.array([object()] * 18)), dict(manifest), pickle=True)
    assert info.value.field == "npz[classes]"
    garbage = b"PK\x03\x04 not really a zip"
    with pytest.raises(InvalidInputError) as info:
        load_model_bytes(garbage, json.dumps(dict(manifest, npz_sha256=safe_npz.sha256_hex(garbage))))
    assert info.value.field == "npz"
    with pytest.raises(InvalidInputError) as info:
        load_model_bytes(b"", "[]")
    assert info.value.field == "manifest"
    with pytest.raises(InvalidInputError) as info:
        load_model(tmp_path / "absent")
    assert info.value.field == "manifest"

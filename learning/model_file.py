"""Safe LVQ model files: ``base.npz`` (arrays, no pickle) + ``base.json`` (manifest).

The npz holds ``prototypes`` (S1, d) float64, ``prototype_class_index`` (S1,) int64 into ``classes`` (S2,)
int64 (classes 1..18), and ``mean``/``scale`` (d,) float64 when the model standardizes. The manifest holds
the format and its version, the estimator parameters, the classes, the normalization (also as lists, checked
against the npz), training metrics, data provenance, the code version, and the npz's sha256, which loading
checks before reading any array. Loading rebuilds the estimator from parameters and arrays only; it never
unpickles or imports anything named in the file.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from learning import safe_npz
from learning.classes import N_CLASSES
from learning.errors import InvalidInputError
from learning.features import N_FEATURES
from learning.lvq import LVQClassifier, one_hot_layer

FORMAT = "liveline-lvq-model"
FORMAT_VERSION = 1
_PARAMETERS = tuple(LVQClassifier._get_param_names())
# Generous bounds for a five-feature, 18-class network; anything larger is not a model this code wrote.
#: Most prototypes a model file may hold; ``train_model`` and ``liveline train --prototypes`` refuse more.
MAX_PROTOTYPES = 10_000
_MAX_FEATURES = 1_000


def code_version() -> str:
    """Installed version of the ``liveline-studio`` distribution, or ``"unknown"`` outside an install."""
    try:
        return metadata.version("liveline-studio")
    except metadata.PackageNotFoundError:
        return "unknown"


def _jsonable(value: object) -> Any:
    """numpy scalars/arrays -> Python, recursively; everything else must already be JSON-able.

    Returns a JSON value (dict, list, str, number, bool or None), typed ``Any`` as ``json.loads`` is.
    """
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _parameters_for_file(model: LVQClassifier) -> dict[str, Any]:
    params = model.get_params()
    if isinstance(params["random_state"], np.random.Generator):
        params["random_state"] = None  # a generator's state is not a reproducible seed; provenance keeps the seed
    if params["class_shares"] is not None:
        params["class_shares"] = np.asarray(params["class_shares"], dtype=np.float64).tolist()
    jsonable: dict[str, Any] = _jsonable(params)
    return jsonable


def save_model(
    model: LVQClassifier,
    path: str | os.PathLike[str],
    *,
    metrics: Mapping[str, Any] | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``path.npz`` + ``path.json`` atomically; returns the npz path.

    ``metrics`` (e.g. accuracy, confusion matrix, per-class recall) and ``provenance`` (datasets, seed,
    line parameters, ...) must be JSON-able after numpy values become Python values.
    """
    if not isinstance(model, LVQClassifier) or not hasattr(model, "prototypes_"):
        raise InvalidInputError("model", "must be a fitted LVQClassifier")
    classes = np.asarray(model.classes_)
    if classes.dtype.kind not in "iu" or classes.min() < 1 or classes.max() > N_CLASSES:
        raise InvalidInputError(
            "model.classes_",
            f"{classes.tolist()} are not contact-state classes",
            allowed="integers 1..18",
        )
    prototype_class_index = np.searchsorted(classes, model.prototype_classes_).astype(np.int64)
    arrays = {
        "prototypes": np.asarray(model.prototypes_, dtype=np.float64),
        "prototype_class_index": prototype_class_index,
        "classes": classes.astype(np.int64),
    }
    standardized = getattr(model, "mean_", None) is not None
    if standardized:
        arrays["mean"] = np.asarray(model.mean_, dtype=np.float64)
        arrays["scale"] = np.asarray(model.scale_, dtype=np.float64)
    manifest = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "code_version": code_version(),
        "estimator": "LVQClassifier",
        "parameters": _parameters_for_file(model),
        "classes": classes.tolist(),
        "n_prototypes": int(arrays["prototypes"].shape[0]),
        "n_features": int(arrays["prototypes"].shape[1]),
        "n_iter": int(getattr(model, "n_iter_", 0)),
        "normalization": (
            {"kind": "standardize", "mean": arrays["mean"].tolist(), "scale": arrays["scale"].tolist()}
            if standardized
            else {"kind": "none"}
        ),
        "metrics": _jsonable(metrics or {}),
        "provenance": _jsonable(provenance or {}),
    }
    try:
        json.dumps(manifest, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError("metrics/provenance", f"is not JSON-serialisable ({exc})") from None
    _check_metrics(manifest)  # a file this writes must load
    npz_path, _ = safe_npz.write_pair(path, arrays, manifest)
    return npz_path


def load_model(
    path: str | os.PathLike[str], *, n_features: int | None = N_FEATURES
) -> tuple[LVQClassifier, dict[str, Any]]:
    """Read a pair written by :func:`save_model` (``base``, ``base.npz`` or ``base.json``): (model, manifest)."""
    data, text = safe_npz.read_pair(path)
    return load_model_bytes(data, text, n_features=n_features)


def _require(manifest: Mapping[str, Any], key: str, kind: type, allowed: str) -> Any:
    """``manifest[key]`` if it is a ``kind`` (never a bool), else :class:`InvalidInputError` naming the key."""
    value = manifest.get(key)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise InvalidInputError(f"manifest.{key}", f"{value!r} is invalid", allowed=allowed)
    return value


def _parameters(manifest: Mapping[str, Any]) -> dict[str, Any]:
    params: dict[str, Any] = _require(manifest, "parameters", dict, "object of LVQClassifier parameters")
    unknown = sorted(set(params) - set(_PARAMETERS))
    if unknown:
        raise InvalidInputError(
            f"manifest.parameters.{unknown[0]}",
            "is not a parameter",
            allowed=", ".join(_PARAMETERS),
        )
    model = LVQClassifier(**params)
    try:
        model._check_params()
    except InvalidInputError as exc:
        raise InvalidInputError(f"manifest.parameters.{exc.field}", str(exc), allowed=exc.allowed) from None
    return params


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_metrics(manifest: dict[str, Any]) -> None:
    """``metrics`` is an object whose ``accuracy``, ``confusion`` and ``per_class_recall`` (when present) are
    what the API serves: a share in [0, 1], an 18×18 matrix of counts, 18 shares in [0, 1] or null."""
    metrics = manifest.get("metrics", {})
    if not isinstance(metrics, dict):
        raise InvalidInputError("manifest.metrics", f"{metrics!r} is invalid", allowed="a JSON object")
    accuracy = metrics.get("accuracy")
    if accuracy is not None and not (_is_number(accuracy) and 0.0 <= accuracy <= 1.0):
        raise InvalidInputError("manifest.metrics.accuracy", f"{accuracy!r} is invalid", allowed="null or 0..1")
    confusion = metrics.get("confusion")
    if confusion is not None and not (
        isinstance(confusion, list)
        and len(confusion) == N_CLASSES
        and all(
            isinstance(row, list)
            and len(row) == N_CLASSES
            and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in row)
            for row in confusion
        )
    ):
        raise InvalidInputError(
            "manifest.metrics.confusion",
            "is not a confusion matrix",
            allowed=f"null or {N_CLASSES}×{N_CLASSES} integer counts >= 0 (rows = true class)",
        )
    recall = metrics.get("per_class_recall")
    if recall is not None and not (
        isinstance(recall, list)
        and len(recall) == N_CLASSES
        and all(v is None or (_is_number(v) and 0.0 <= v <= 1.0) for v in recall)
    ):
        raise InvalidInputError(
            "manifest.metrics.per_class_recall",
            "is not a list of recalls",
            allowed=f"null or {N_CLASSES} values in 0..1 or null",
        )


def _normalization_arrays(
    arrays: dict[str, np.ndarray], normalization: dict[str, Any], n_features: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, scale)`` of a standardizing model, checked against the manifest's lists."""
    for name in ("mean", "scale"):
        arr = arrays[name]
        if arr.dtype != np.float64 or arr.shape != (n_features,) or not np.all(np.isfinite(arr)):
            raise InvalidInputError(
                f"npz[{name}]",
                f"is {arr.dtype} {arr.shape}",
                allowed=f"finite float64 ({n_features},)",
            )
        listed = normalization.get(name)
        same = (
            isinstance(listed, list)
            and len(listed) == arr.size
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in listed)
        )
        if not same or not np.array_equal(np.asarray(listed, dtype=np.float64), arr):
            raise InvalidInputError(f"manifest.normalization.{name}", "disagrees with the npz")
    if np.any(arrays["scale"] <= 0):
        raise InvalidInputError("npz[scale]", "must be positive")
    return arrays["mean"], arrays["scale"]


def _prototypes(arrays: dict[str, np.ndarray], manifest: dict[str, Any], n_features: int | None) -> np.ndarray:
    W = arrays["prototypes"]
    sized = W.ndim == 2 and 1 <= W.shape[0] <= MAX_PROTOTYPES and 1 <= W.shape[1] <= _MAX_FEATURES
    if W.dtype != np.float64 or not sized:
        raise InvalidInputError("npz[prototypes]", f"is {W.dtype} {W.shape}", allowed="float64 (S1, d)")
    if not np.all(np.isfinite(W)):
        raise InvalidInputError("npz[prototypes]", "is not finite")
    if n_features is not None and W.shape[1] != n_features:
        raise InvalidInputError(
            "npz[prototypes]", f"has {W.shape[1]} features per prototype", allowed=f"(S1, {n_features})"
        )
    if manifest.get("n_features", W.shape[1]) != W.shape[1]:
        raise InvalidInputError("manifest.n_features", f"{manifest.get('n_features')!r} disagrees with npz[prototypes]")
    return W


def load_model_bytes(
    npz_bytes: bytes, manifest_json: str | bytes, *, n_features: int | None = N_FEATURES
) -> tuple[LVQClassifier, dict[str, Any]]:
    """Validate uploaded npz bytes + manifest text and rebuild the model: (model, manifest).

    ``n_features`` is the width of the feature vectors the model will classify (the cell's
    :data:`learning.features.N_FEATURES`); ``None`` accepts any width. Every malformed input raises
    :class:`InvalidInputError` naming the entry (``manifest.<key>`` or ``npz[<entry>]``).
    """
    manifest = safe_npz.parse_manifest(manifest_json, kind=FORMAT, versions=(FORMAT_VERSION,))
    safe_npz.check_checksum(npz_bytes, manifest)
    params = _parameters(manifest)
    _check_metrics(manifest)
    normalization = _require(manifest, "normalization", dict, '{"kind": "none" | "standardize", ...}')
    kind = normalization.get("kind")
    if kind not in ("none", "standardize"):
        raise InvalidInputError("manifest.normalization.kind", f"{kind!r} is invalid", allowed="none, standardize")
    standardized = kind == "standardize"
    if bool(params.get("standardize", False)) != standardized:
        raise InvalidInputError("manifest.normalization.kind", f"{kind!r} contradicts parameters.standardize")
    required = {"prototypes", "prototype_class_index", "classes"} | ({"mean", "scale"} if standardized else set())
    arrays = safe_npz.read_npz(npz_bytes, required=required, max_elements=MAX_PROTOTYPES * _MAX_FEATURES)

    W = _prototypes(arrays, manifest, n_features)
    classes = arrays["classes"]
    if classes.dtype != np.int64 or classes.ndim != 1 or classes.size == 0:
        raise InvalidInputError("npz[classes]", f"is {classes.dtype} {classes.shape}", allowed="int64 (S2,)")
    if classes.min() < 1 or classes.max() > N_CLASSES or np.any(np.diff(classes) <= 0):
        raise InvalidInputError(
            "npz[classes]",
            f"{classes.tolist()} is not an increasing set of classes",
            allowed="1..18",
        )
    index = arrays["prototype_class_index"]
    if index.dtype != np.int64 or index.shape != (W.shape[0],):
        raise InvalidInputError(
            "npz[prototype_class_index]",
            f"is {index.dtype} {index.shape}",
            allowed=f"int64 ({W.shape[0]},)",
        )
    if index.min() < 0 or index.max() >= classes.size:
        raise InvalidInputError(
            "npz[prototype_class_index]",
            "points outside classes",
            allowed=f"0..{classes.size - 1}",
        )
    if np.any(np.diff(index) < 0) or np.unique(index).size != classes.size:
        raise InvalidInputError("npz[prototype_class_index]", "must be sorted and give every class a neuron")
    if manifest.get("classes") != classes.tolist():
        raise InvalidInputError("manifest.classes", f"{manifest.get('classes')!r} disagrees with npz[classes]")
    if params.get("n_prototypes", 30) != W.shape[0]:
        raise InvalidInputError(
            "manifest.parameters.n_prototypes",
            f"disagrees with npz[prototypes] ({W.shape[0]} rows)",
        )

    shares = params.get("class_shares")
    if shares is not None and not (
        isinstance(shares, list)
        and len(shares) == classes.size
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0 for v in shares)
    ):
        raise InvalidInputError(
            "manifest.parameters.class_shares", f"{shares!r} is invalid", allowed=f"null or {classes.size} shares > 0"
        )
    model = LVQClassifier(**params)
    if standardized:
        model.mean_, model.scale_ = _normalization_arrays(arrays, normalization, W.shape[1])
    model.classes_ = classes
    model.prototypes_ = np.ascontiguousarray(W)
    model.prototype_classes_ = classes[index]
    model.W2_ = one_hot_layer(index, classes.size)
    model.n_features_in_ = int(W.shape[1])
    model.n_iter_ = int(manifest.get("n_iter", 0)) if isinstance(manifest.get("n_iter"), int) else 0
    return model, manifest

"""The immutable labelled feature dataset and its ``.npz`` + JSON manifest file.

One row is one feature sample (paper Section 3.3): the 15 Hz window mean of (Fx, Fy, Fz [N], Mx, Mz [N·m])
with its class 1..18 and where it came from (line type, probe case, recording, take within the recording,
time in the recording, measured or fuzzy-generated, label-audit flag).

File format 2 added the ``take`` column; format-1 files load with every ``take`` = :data:`NO_TAKE`.
"""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from learning import safe_npz
from learning.classes import CLASSES, N_CLASSES, validate_labels
from learning.errors import InvalidInputError
from learning.features import FEATURE_NAMES, N_FEATURES

FORMAT = "liveline-dataset"
FORMAT_VERSION = 2
#: Versions :meth:`Dataset.from_bytes` reads (1 has no ``take`` column).
READ_VERSIONS = (1, 2)
#: ``take`` of a sample whose take was not recorded (virtual samples, format-1 files).
NO_TAKE = -1
SOURCES: tuple[str, ...] = ("measured", "virtual")
#: Longest line-type name, characters (as ``sim.line_type.MAX_NAME_LENGTH``).
MAX_LINE_NAME_CHARS = 64
#: Most samples (rows) one dataset file may hold, beside the decoded-bytes bound
#: :data:`learning.safe_npz.MAX_ARRAY_BYTES`.
#:
#: Why rows too: the bytes bound lets a file of short text columns hold ~2.5 M rows, and the costs that
#: follow a dataset around scale with rows, not bytes: its exports (500 000 rows: 3–8 s and
#: 200–400 MB, measured), training and the label audit. Why this value: the paper's dataset is 5 400
#: samples (18 cases × 300); a generation job makes at most 100 000; a dataset of 1 000 recordings (the
#: most ``from_recordings`` takes) at the default protocol is 300 000. 500 000 leaves room for merging
#: several of those while keeping a file at ~95 MB decoded, under the bytes bound for names of typical
#: length. Only files are bounded: a study's in-memory datasets are never stored.
MAX_SAMPLES = 500_000
#: Column name -> required on-disk dtype.
_COLUMNS: dict[str, np.dtype] = {
    "X": np.dtype(np.float64),
    "y": np.dtype(np.int64),
    "line": np.dtype("U"),
    "case": np.dtype(np.int64),
    "recording": np.dtype("U"),
    "time_s": np.dtype(np.float64),
    "source": np.dtype("U"),
    "flagged": np.dtype(np.bool_),
    "take": np.dtype(np.int64),
}
#: Columns a file may lack, with the value every row then gets.
_OPTIONAL_COLUMNS = {"take": NO_TAKE}


def check_n_samples(n_samples: int, *, field: str) -> None:
    """Refuse a dataset of more than :data:`MAX_SAMPLES` rows.

    Raises :class:`InvalidInputError` naming ``field`` with the allowed range.
    """
    if n_samples > MAX_SAMPLES:
        raise InvalidInputError(field, f"{n_samples} samples is too many", allowed=f"1..{MAX_SAMPLES} samples")


def _json_copy(meta: object) -> dict[str, Any]:
    if not isinstance(meta, dict):
        raise InvalidInputError("meta", f"must be a dict, got {type(meta).__name__}")
    try:
        copied: dict[str, Any] = json.loads(json.dumps(meta, allow_nan=False))
        return copied
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            "meta",
            f"is not JSON-serialisable ({exc})",
            allowed="str/number/bool/None/list/dict",
        ) from None


def _strings(name: str, value: object, n: int) -> npt.NDArray[np.str_]:
    arr = np.asarray(value)
    if arr.dtype.kind == "O" and all(isinstance(v, str) for v in arr.ravel()):
        arr = arr.astype(str)
    if arr.dtype.kind != "U":
        raise InvalidInputError(name, f"must hold strings, got dtype {arr.dtype}", allowed="str array")
    if arr.shape != (n,):
        raise InvalidInputError(name, f"must have shape ({n},), got {arr.shape}")
    return arr


def _numbers(name: str, value: object, n: int, dtype: np.dtype) -> np.ndarray:
    arr = np.asarray(value)
    if arr.shape != (n,):
        raise InvalidInputError(name, f"must have shape ({n},), got {arr.shape}")
    if arr.dtype.kind not in "biuf":
        raise InvalidInputError(name, f"must be numeric, got dtype {arr.dtype}")
    if dtype.kind == "i":
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr) & (arr == np.round(arr))):
            raise InvalidInputError(name, "must hold whole numbers", allowed="integers")
    elif not np.all(np.isfinite(arr)):
        raise InvalidInputError(name, "must be finite")
    return arr.astype(dtype)


@dataclass(frozen=True, eq=False, repr=False)
class Dataset:
    """Labelled feature samples; every array is read-only and ``meta`` is a private JSON copy.

    ``X`` (n, 5) float64 in :data:`learning.features.FEATURE_NAMES` order (N, N·m); ``y`` (n,) int64 classes
    1..18; ``line`` (n,) str line-type name; ``case`` (n,) int64 probe case 1..18 (0 for virtual samples);
    ``recording`` (n,) str recording id; ``time_s`` (n,) float64 sample time within its recording, s;
    ``source`` (n,) str ``"measured"`` | ``"virtual"``; ``flagged`` (n,) bool label-audit flag;
    ``take`` (n,) int64 index >= 0 of the take (one continuous stretch of contact between two re-seats of
    the line) within its recording, or :data:`NO_TAKE` (−1, the default) when not recorded; samples of one
    take are correlated, so validation splits hold out whole takes (:meth:`take_groups`);
    ``meta`` JSON-able provenance (name, seed, line parameters, code version, ...).
    """

    X: np.ndarray
    y: np.ndarray
    line: np.ndarray
    case: np.ndarray
    recording: np.ndarray
    time_s: np.ndarray
    source: np.ndarray
    flagged: np.ndarray
    take: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        X = np.asarray(self.X)
        if X.ndim != 2 or X.shape[1] != N_FEATURES:
            raise InvalidInputError(
                "X",
                f"must have shape (n, {N_FEATURES}), got {X.shape}",
                allowed=", ".join(FEATURE_NAMES),
            )
        if X.dtype.kind not in "biuf":
            raise InvalidInputError("X", f"must be numeric, got dtype {X.dtype}")
        X = X.astype(np.float64)
        if not np.all(np.isfinite(X)):
            row = int(np.argwhere(~np.isfinite(X))[0, 0])
            raise InvalidInputError("X", f"row {row} is not finite", allowed="finite N and N·m values")
        n = X.shape[0]
        if np.asarray(self.y).dtype.kind not in "biuf":
            raise InvalidInputError(
                "y",
                f"must be numeric, got dtype {np.asarray(self.y).dtype}",
                allowed="integers 1..18",
            )
        y = validate_labels(self.y, field="y")
        if y.shape != (n,):
            raise InvalidInputError("y", f"must have shape ({n},), got {y.shape}")
        case = _numbers("case", self.case, n, np.dtype(np.int64))
        if case.size and (case.min() < 0 or case.max() > N_CLASSES):
            raise InvalidInputError(
                "case",
                f"value {case[(case < 0) | (case > N_CLASSES)][0]} is out of range",
                allowed="0..18",
            )
        source = _strings("source", self.source, n)
        bad = ~np.isin(source, SOURCES)
        if bad.any():
            raise InvalidInputError("source", f"{source[bad][0]!r} is not a source", allowed=", ".join(SOURCES))
        flagged = np.asarray(self.flagged)
        if flagged.dtype != np.bool_ or flagged.shape != (n,):
            raise InvalidInputError("flagged", f"must be a ({n},) bool array, got {flagged.dtype} {flagged.shape}")
        take = (
            np.full(n, NO_TAKE, dtype=np.int64)
            if self.take is None
            else _numbers("take", self.take, n, np.dtype(np.int64))
        )
        if take.size and take.min() < NO_TAKE:
            raise InvalidInputError(
                "take",
                f"value {take[take < NO_TAKE][0]} is out of range",
                allowed=f">= 0, or {NO_TAKE} for not recorded",
            )
        columns = {
            "X": X,
            "y": y,
            "line": _strings("line", self.line, n),
            "case": case,
            "recording": _strings("recording", self.recording, n),
            "time_s": _numbers("time_s", self.time_s, n, np.dtype(np.float64)),
            "source": source,
            "flagged": flagged,
            "take": take,
        }
        for name, column in columns.items():
            private = np.array(column, copy=True)  # never share memory with the caller's arrays
            private.setflags(write=False)
            object.__setattr__(self, name, private)
        object.__setattr__(self, "meta", _json_copy(self.meta))

    @classmethod
    def from_arrays(
        cls,
        X: npt.ArrayLike,
        y: np.ndarray,
        *,
        line: str | Sequence[str],
        recording: str | Sequence[str],
        case: int | Sequence[int] = 0,
        time_s: float | Sequence[float] | None = None,
        source: str | Sequence[str] = "measured",
        flagged: bool | Sequence[bool] = False,
        take: int | Sequence[int] = NO_TAKE,
        meta: dict[str, Any] | None = None,
    ) -> Dataset:
        """Build a dataset, broadcasting scalar provenance to every row; ``time_s`` defaults to 0.

        ``take``: per-sample take index within its recording (a probe recorder passes the take each
        feature window came from); default :data:`NO_TAKE`.
        """
        X = np.asarray(X)
        n = X.shape[0] if X.ndim >= 1 else 0

        def column(value: object, dtype: type | None) -> np.ndarray:
            arr = np.asarray(value, dtype=dtype)
            return np.broadcast_to(arr, (n,)).copy() if arr.ndim == 0 else arr

        return cls(
            X=X,
            y=y,
            line=column(line, str),
            case=column(case, None),
            recording=column(recording, str),
            time_s=column(0.0 if time_s is None else time_s, None),
            source=column(source, str),
            flagged=column(flagged, None),
            take=column(take, None),
            meta={} if meta is None else meta,
        )

    def __repr__(self) -> str:
        lines = sorted(set(self.line.tolist()))
        return f"Dataset(n={len(self)}, lines={lines}, name={self.meta.get('name')!r})"

    def __len__(self) -> int:
        return int(self.X.shape[0])

    def class_counts(self) -> dict[int, int]:
        """Samples per class 1..18 (zeros included)."""
        counts = np.bincount(self.y, minlength=N_CLASSES + 1)[1:]
        return {k: int(c) for k, c in zip(CLASSES, counts, strict=True)}

    def take_groups(self) -> npt.NDArray[np.int64]:
        """(n,) int64 group id per sample, one id per (recording, take) pair, numbered from 0 in order of
        first appearance; samples with ``take`` = :data:`NO_TAKE` share one group per recording."""
        keys = np.char.add(np.char.add(self.recording, "\x00"), np.asarray(self.take).astype(str))
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        rank = np.empty(first.size, dtype=np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(first.size)
        return rank[inverse.ravel()]

    def subset(self, mask: npt.ArrayLike, *, meta: dict[str, Any] | None = None) -> Dataset:
        """Rows selected by a boolean mask or an index array, same ``meta`` unless given."""
        index = np.asarray(mask)
        return Dataset(
            **{name: getattr(self, name)[index] for name in _COLUMNS},
            meta=self.meta if meta is None else meta,
        )

    def manifest(self) -> dict[str, Any]:
        """The JSON manifest written next to the npz (without the checksum fields)."""
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "n_samples": len(self),
            "feature_names": list(FEATURE_NAMES),
            "counts_per_class": {str(k): c for k, c in self.class_counts().items()},
            "counts_per_source": {s: int(np.sum(self.source == s)) for s in SOURCES},
            "lines": sorted(set(self.line.tolist())),
            "n_recordings": len(set(self.recording.tolist())),
            "n_flagged": int(self.flagged.sum()),
            "meta": self.meta,
        }

    def check_storable(self, *, field: str = "dataset") -> None:
        """Refuse what :meth:`load` would refuse for its size: more than :data:`MAX_SAMPLES` rows or
        more than :data:`learning.safe_npz.MAX_ARRAY_BYTES` of arrays. Raises :class:`InvalidInputError`
        naming ``field``."""
        check_n_samples(len(self), field=field)
        n_bytes = sum(getattr(self, name).nbytes for name in _COLUMNS)
        if n_bytes > safe_npz.MAX_ARRAY_BYTES:
            raise InvalidInputError(
                field, f"the arrays would take {n_bytes} bytes", allowed=f"<= {safe_npz.MAX_ARRAY_BYTES} bytes in all"
            )

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``path.npz`` (deflated) + ``path.json`` (each to a temp name, then ``os.replace``); returns
        the npz path. Raises :class:`InvalidInputError` (:meth:`check_storable`) for a dataset too large to
        load back, writing nothing."""
        self.check_storable()
        arrays = {name: getattr(self, name) for name in _COLUMNS}
        # Deflated: ~4.6 times smaller on disk; a 500 000-sample load takes ~0.23 s instead of ~0.17 s.
        npz_path, _ = safe_npz.write_pair(path, arrays, self.manifest(), compress=True)
        return npz_path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Dataset:
        """Read a pair written by :meth:`save`, checking checksum, entries, shapes, dtypes, labels, finiteness."""
        data, text = safe_npz.read_pair(path)
        return cls.from_bytes(data, text)

    @classmethod
    def from_bytes(cls, npz_data: bytes, manifest_json: str | bytes) -> Dataset:
        """Validate and build a dataset from uploaded npz bytes (stored or deflated) and manifest text (no
        filesystem access). Raises :class:`InvalidInputError` naming the entry; a column of more than
        :data:`MAX_SAMPLES` rows is refused from its header, before any data is read."""
        manifest = safe_npz.parse_manifest(manifest_json, kind=FORMAT, versions=READ_VERSIONS)
        safe_npz.check_checksum(npz_data, manifest)
        absent = set(_OPTIONAL_COLUMNS) if manifest.get("format_version") == 1 else set()
        arrays = safe_npz.read_npz(npz_data, required=set(_COLUMNS) - absent, max_rows=MAX_SAMPLES)
        n_rows = arrays["X"].shape[0] if arrays["X"].ndim == 2 else 0
        for name in absent:
            arrays[name] = np.full(n_rows, _OPTIONAL_COLUMNS[name], dtype=_COLUMNS[name])
        for name, dtype in _COLUMNS.items():
            arr = arrays[name]
            ok = arr.dtype.kind == "U" if dtype.kind == "U" else arr.dtype == dtype
            if not ok:
                raise InvalidInputError(f"npz[{name}]", f"has dtype {arr.dtype}", allowed=str(dtype))
        if arrays["line"].dtype.itemsize // 4 > MAX_LINE_NAME_CHARS:  # the stored line name's length
            raise InvalidInputError(
                "npz[line]", "holds names that are too long", allowed=f"<= {MAX_LINE_NAME_CHARS} characters"
            )
        n = arrays["X"].shape[0] if arrays["X"].ndim == 2 else -1
        for name, arr in arrays.items():
            expected = (n, N_FEATURES) if name == "X" else (n,)
            if arr.shape != expected:
                raise InvalidInputError(f"npz[{name}]", f"has shape {arr.shape}", allowed=f"{expected} with n = len(X)")
        meta = manifest.get("meta", {})
        try:
            dataset = cls(**arrays, meta=meta)
        except InvalidInputError as exc:
            where = "manifest.meta" if exc.field == "meta" else f"npz[{exc.field}]"
            raise InvalidInputError(where, str(exc), allowed=exc.allowed) from None
        if manifest.get("n_samples") != len(dataset):
            raise InvalidInputError(
                "manifest.n_samples", f"{manifest.get('n_samples')!r} disagrees with the npz", allowed=str(len(dataset))
            )
        return dataset

    @classmethod
    def concat(cls, datasets: Iterable[Dataset], *, meta: dict[str, Any] | None = None) -> Dataset:
        """Rows of all ``datasets`` in order; ``meta`` defaults to ``{"concat_of": [each meta]}``."""
        parts = list(datasets)
        if not parts:
            raise InvalidInputError("datasets", "is empty", allowed="at least one Dataset")
        for i, d in enumerate(parts):
            if not isinstance(d, Dataset):
                raise InvalidInputError(f"datasets[{i}]", f"is a {type(d).__name__}", allowed="Dataset")
        merged = {name: np.concatenate([getattr(d, name) for d in parts]) for name in _COLUMNS}
        if meta is None:
            meta = {"concat_of": [copy.deepcopy(d.meta) for d in parts]}
        return cls(**merged, meta=meta)

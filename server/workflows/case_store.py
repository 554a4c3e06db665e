"""Recorded probe cases kept on disk by key, so an interrupted probe (``liveline paper``) resumes.

A :class:`CaseStore` is a :class:`~server.workflows.parallel.ResultStore` of
:class:`~server.workflows.probe.CaseRecording` results: one ``<key>.npz`` + ``<key>.json`` pair a case, written
with :func:`learning.safe_npz.write_pair` (the npz first, then the manifest with its checksum) and read back
without pickle. A pair that is missing, torn or not a case recording counts as not stored, so the case is
recorded again; nothing unreadable is ever returned.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from learning import safe_npz
from learning.errors import LearningError
from server.workflows.probe import CaseRecording
from sim.recorder import TRACE_FIELDS

FORMAT = "liveline-probe-case"
FORMAT_VERSION = 1
#: Array fields of a recording (besides the ``trace_*`` members of its 1 kHz trace).
_ARRAYS = ("X", "time_s", "take", "motion_mm", "roll_deg", "flagged")


def _arrays(recording: CaseRecording) -> dict[str, np.ndarray]:
    arrays = {name: np.asarray(getattr(recording, name)) for name in _ARRAYS}
    arrays.update({f"trace_{name}": np.asarray(value) for name, value in recording.trace.items()})
    return arrays


class CaseStore:
    """Case recordings by key in the folder ``root`` (created on the first save)."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)

    def _base(self, key: str) -> Path:
        if not key.isalnum():  # keys are digests; never a path
            raise ValueError(f"a case key must be alphanumeric, got {key!r}")
        return self.root / key

    def save(self, key: str, result: Any) -> None:
        """Write ``result`` (a :class:`CaseRecording`) under ``key``."""
        recording: CaseRecording = result
        manifest = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "label": int(recording.label),
            "line": recording.line,
            "seed": int(recording.seed),
            "n_steps": int(recording.n_steps),
            "reasons": list(recording.reasons),
            "take_ends": list(recording.take_ends),
            "trace_fields": list(recording.trace),
        }
        self.root.mkdir(parents=True, exist_ok=True)
        safe_npz.write_pair(self._base(key), _arrays(recording), manifest, compress=True)

    def load(self, keys: Sequence[str]) -> dict[str, Any]:
        """The readable stored recordings among ``keys``."""
        found: dict[str, Any] = {}
        for key in keys:
            recording = self._read(key)
            if recording is not None:
                found[key] = recording
        return found

    def _read(self, key: str) -> CaseRecording | None:
        base = self._base(key)
        if not base.with_suffix(".json").is_file():
            return None
        try:
            data, text = safe_npz.read_pair(base)
            manifest = safe_npz.parse_manifest(text, kind=FORMAT, versions=(FORMAT_VERSION,))
            safe_npz.check_checksum(data, manifest)
            trace_fields = [str(name) for name in manifest["trace_fields"]]
            if not set(trace_fields) <= set(TRACE_FIELDS):
                return None
            arrays = safe_npz.read_npz(data, required={*_ARRAYS, *(f"trace_{name}" for name in trace_fields)})
            return CaseRecording(
                **{name: arrays[name] for name in _ARRAYS},
                label=int(manifest["label"]),
                reasons=tuple(str(r) for r in manifest["reasons"]),
                take_ends=tuple(str(e) for e in manifest["take_ends"]),
                n_steps=int(manifest["n_steps"]),
                trace={name: arrays[f"trace_{name}"] for name in trace_fields},
                line=str(manifest["line"]),
                seed=int(manifest["seed"]),
            )
        except (LearningError, KeyError, TypeError, ValueError):
            return None  # torn, foreign or from another format version: record the case again

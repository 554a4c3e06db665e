"""The provenance block every export carries: what the data is, where it came from, and its frame and units.

The same JSON object is written as the LeRobot dataset card's metadata block, the Parquet schema metadata
(key :data:`METADATA_KEY`), the CSV sidecar (``<file>.csv-metadata.json``) and the HDF5 ``env_args``.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from learning.dataset import Dataset
from learning.model_file import code_version
from sim.protocol import ProbeProtocol

#: Key of the provenance JSON in Parquet schema metadata and HDF5 attributes.
METADATA_KEY = "liveline"
FORMAT = "liveline-export"
FORMAT_VERSION = 1
FRAME = (
    "paper frame: y is the insertion axis (the line moves in -y), x lateral, z up, sleeve roll phi about x; "
    "the wrench is the wrist force/torque sensor's, taken about the clamp"
)
UNITS = {"force": "N", "moment": "N·m", "length": "mm", "angle": "deg", "time": "s"}


def provenance(dataset: Dataset, *, rate: str, fps: float, dataset_id: str | None = None) -> dict[str, Any]:
    """JSON-able provenance of ``dataset`` exported at ``rate`` (``frames`` | ``raw``) and ``fps``.

    ``protocol`` is the probe protocol stored with the dataset, or the defaults (``protocol_stored`` says
    which); ``dataset_meta`` is the dataset's own metadata, whole (seeds, line parameters, audit, and
    ``derived_from`` for a derived dataset).
    """
    meta = dataset.meta
    stored = meta.get("protocol")
    lines = sorted(set(dataset.line.tolist()))
    line_params = meta.get("lines") or ({lines[0]: meta["line"]} if "line" in meta and len(lines) == 1 else {})
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "dataset_id": dataset_id,
        "name": meta.get("name"),
        "rate": rate,
        "fps": fps,
        "line_types": lines,
        "line_params": line_params,
        "protocol": stored if isinstance(stored, dict) else ProbeProtocol().to_dict(),
        "protocol_stored": isinstance(stored, dict),
        "seeds": {key: meta[key] for key in ("seed", "seeds") if key in meta},
        "producer_code_version": meta.get("code_version"),
        "exporter_code_version": code_version(),
        "frame": FRAME,
        "units": UNITS,
        "n_samples": len(dataset),
        "n_measured": int(np.sum(dataset.source == "measured")),
        "n_virtual": int(np.sum(dataset.source == "virtual")),
        "n_flagged": int(dataset.flagged.sum()),
        "derived_from": meta.get("derived_from"),
        "dataset_meta": meta,
    }


def provenance_json(block: dict[str, Any]) -> str:
    """The block as compact, strict JSON (no NaN)."""
    return json.dumps(block, allow_nan=False, sort_keys=True, ensure_ascii=False)

"""Where an export's inputs come from: a stored dataset and the 1 kHz traces of its recordings, or a
dataset ``.npz`` file (which holds the 15 Hz samples only)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from learning.dataset import Dataset
from server.errors import Conflict, NotFound


def stored_traces(services: Any, dataset: Dataset) -> dict[str, dict[str, np.ndarray]]:
    """The traces of the dataset's recordings that the database still holds, by recording id.

    Recordings that were discarded, or ids that never were recordings (uploads, virtual samples), have none.
    """
    traces: dict[str, dict[str, np.ndarray]] = {}
    for recording_id in dict.fromkeys(dataset.recording[dataset.source == "measured"].tolist()):
        try:
            traces[recording_id] = services.recordings.trace(recording_id)
        except (NotFound, Conflict):
            continue
    return traces


def load_stored(services: Any, dataset_id: str) -> tuple[Dataset, dict[str, dict[str, np.ndarray]], str]:
    """``(dataset, traces, name)`` of a stored dataset."""
    row = services.datasets.get(dataset_id)
    dataset = services.datasets.load(dataset_id)
    return dataset, stored_traces(services, dataset), row.name


def load_file(path: Path) -> tuple[Dataset, dict[str, dict[str, np.ndarray]], str]:
    """``(dataset, {}, name)`` of a dataset ``.npz`` file (its ``.json`` manifest beside it)."""
    dataset = Dataset.load(path)
    return dataset, {}, str(dataset.meta.get("name") or Path(path).stem)

"""Dataset exports: Parquet, CSV, and a LeRobot-v3-style folder (zipped).

Each export is built in memory from the stored dataset; file names inside archives are fixed by this
module, never taken from a request.

LeRobot layout (one episode per recording, one frame per 15 Hz sample)::

    data/chunk-000/file-000.parquet   observation.state (5 float32: Fx, Fy, Fz N, Mx, Mz N·m), action (int64
                                      class 1..18), timestamp s, frame_index, episode_index, index, task_index,
                                      source, flagged
    meta/info.json                    codebase_version, fps, totals, features (dtype, shape, names), data_path
    meta/stats.json                   per numeric feature: min, max, mean, std, count
    meta/tasks.jsonl                  one line per class: {"task_index": k-1, "task": "<motion of class k>"}
    meta/episodes.jsonl               one line per recording: episode_index, recording id, line, case, length
"""

from __future__ import annotations

import io
import json
import zipfile
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from learning.classes import CLASSES, motion_of
from learning.dataset import Dataset
from learning.features import FEATURE_NAMES
from server.errors import Invalid

EXPORT_FORMATS = {
    "parquet": ("application/vnd.apache.parquet", ".parquet"),
    "csv": ("text/csv", ".csv"),
    "lerobot": ("application/zip", "-lerobot.zip"),
}
#: Samples per second of a dataset's frames (the feature rate).
FPS = 15


def _table(dataset: Dataset) -> pa.Table:
    columns: dict[str, Any] = {name: dataset.X[:, i] for i, name in enumerate(FEATURE_NAMES)}
    columns.update(
        label=dataset.y,
        line=dataset.line,
        case=dataset.case,
        recording=dataset.recording,
        time_s=dataset.time_s,
        source=dataset.source,
        flagged=dataset.flagged,
    )
    return pa.table(columns)


def to_parquet(dataset: Dataset) -> bytes:
    buffer = io.BytesIO()
    pq.write_table(_table(dataset), buffer)
    return buffer.getvalue()


def to_csv(dataset: Dataset) -> bytes:
    buffer = io.BytesIO()
    pacsv.write_csv(_table(dataset), buffer)
    return buffer.getvalue()


def _stats(values: np.ndarray) -> dict[str, Any]:
    values = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    if len(values) == 0:
        return {"min": [], "max": [], "mean": [], "std": [], "count": [0]}
    return {
        "min": values.min(0).tolist(),
        "max": values.max(0).tolist(),
        "mean": values.mean(0).tolist(),
        "std": values.std(0).tolist(),
        "count": [int(len(values))],
    }


def to_lerobot_zip(dataset: Dataset, *, name: str) -> bytes:
    """The LeRobot-v3-style folder described in the module docstring, as zip bytes."""
    episodes = list(dict.fromkeys(dataset.recording.tolist()))
    episode_index = np.array([episodes.index(r) for r in dataset.recording.tolist()], dtype=np.int64)
    frame_index = np.zeros(len(dataset), dtype=np.int64)
    for e in range(len(episodes)):
        rows = np.flatnonzero(episode_index == e)
        frame_index[rows] = np.arange(len(rows))
    state = dataset.X.astype(np.float32)
    table = pa.table(
        {
            "observation.state": pa.array(state.tolist(), type=pa.list_(pa.float32(), 5)),
            "action": pa.array(dataset.y.astype(np.int64)),
            "timestamp": pa.array(dataset.time_s.astype(np.float32)),
            "frame_index": pa.array(frame_index),
            "episode_index": pa.array(episode_index),
            "index": pa.array(np.arange(len(dataset), dtype=np.int64)),
            "task_index": pa.array((dataset.y - 1).astype(np.int64)),
            "source": pa.array(dataset.source.tolist()),
            "flagged": pa.array(dataset.flagged.tolist()),
        }
    )
    data = io.BytesIO()
    pq.write_table(table, data)
    info = {
        "codebase_version": "v3.0",
        "robot_type": "liveline_dual_arm_sim",
        "fps": FPS,
        "dataset_name": name,
        "total_episodes": len(episodes),
        "total_frames": len(dataset),
        "total_tasks": len(CLASSES),
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": None,
        "features": {
            "observation.state": {"dtype": "float32", "shape": [5], "names": list(FEATURE_NAMES)},
            "action": {"dtype": "int64", "shape": [1], "names": ["contact_class"]},
            "timestamp": {"dtype": "float32", "shape": [1], "names": None},
            "frame_index": {"dtype": "int64", "shape": [1], "names": None},
            "episode_index": {"dtype": "int64", "shape": [1], "names": None},
            "index": {"dtype": "int64", "shape": [1], "names": None},
            "task_index": {"dtype": "int64", "shape": [1], "names": None},
        },
        "meta": dataset.meta,
    }
    stats = {
        "observation.state": _stats(state),
        "action": _stats(dataset.y),
        "timestamp": _stats(dataset.time_s),
        "frame_index": _stats(frame_index),
        "episode_index": _stats(episode_index),
        "task_index": _stats(dataset.y - 1),
    }
    tasks = "".join(json.dumps({"task_index": k - 1, "task": motion_of(k).describe()}) + "\n" for k in CLASSES)
    lines = []
    for e, recording in enumerate(episodes):
        rows = np.flatnonzero(episode_index == e)
        lines.append(
            json.dumps(
                {
                    "episode_index": e,
                    "recording": recording,
                    "line": str(dataset.line[rows[0]]),
                    "case": int(dataset.case[rows[0]]),
                    "length": int(len(rows)),
                    "tasks": sorted({motion_of(int(k)).describe() for k in dataset.y[rows]}),
                }
            )
            + "\n"
        )
    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("data/chunk-000/file-000.parquet", data.getvalue())
        zf.writestr("meta/info.json", json.dumps(info, indent=2, allow_nan=False))
        zf.writestr("meta/stats.json", json.dumps(stats, indent=2, allow_nan=False))
        zf.writestr("meta/tasks.jsonl", tasks)
        zf.writestr("meta/episodes.jsonl", "".join(lines))
    return archive.getvalue()


def export(dataset: Dataset, fmt: str, *, name: str) -> bytes:
    """Export bytes of ``dataset`` in ``fmt`` (one of :data:`EXPORT_FORMATS`)."""
    if fmt == "parquet":
        return to_parquet(dataset)
    if fmt == "csv":
        return to_csv(dataset)
    if fmt == "lerobot":
        return to_lerobot_zip(dataset, name=name)
    raise Invalid(f"unknown export format {fmt!r}", field="format", allowed=", ".join(EXPORT_FORMATS))

"""A LeRobot dataset v3.0 folder of an :class:`~server.exports.record.ExportTable`, written with pyarrow.

Layout (one chunk, one file each; every data column is declared in ``meta/info.json`` ``features``)::

    meta/info.json                              codebase_version "v3.0", fps, totals, features, data_path, splits
    meta/stats.json                             per feature: min, max, mean, std, count, q01, q10, q50, q90, q99
    meta/tasks.parquet                          the 18 contact-class descriptions: pandas index ``task``,
                                                column ``task_index`` (= class - 1)
    meta/episodes/chunk-000/file-000.parquet    LeRobot's episode columns, ``stats/<feature>/<stat>``, and
                                                the take's recording, line, case, take, first_window, source
    data/chunk-000/file-000.parquet             the frames (schema metadata ``liveline``: the provenance)
    README.md                                   dataset card: what, where from, frame and units, provenance

``info.json`` keeps only LeRobot's keys (LeRobot drops unknown ones), so the provenance lives in the card and
in the data file's schema metadata.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from server.exports.provenance import METADATA_KEY, provenance_json
from server.exports.record import TASKS, ExportTable

CODEBASE_VERSION = "v3.0"
ROBOT_TYPE = "liveline_dual_arm_sim"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
STAT_NAMES = ("min", "max", "mean", "std", "count", *QUANTILES)
CHUNKS_SIZE = 1000


def feature_stats(values: np.ndarray) -> dict[str, list[float] | list[int]]:
    """LeRobot's per-feature statistics of ``values`` (n, ...) over the frame axis, one entry per dimension."""
    flat = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    stats: dict[str, list[float] | list[int]] = {
        "min": flat.min(0).tolist(),
        "max": flat.max(0).tolist(),
        "mean": flat.mean(0).tolist(),
        "std": flat.std(0).tolist(),
        "count": [int(len(flat))],
    }
    for name, q in QUANTILES.items():
        stats[name] = np.quantile(flat, q, axis=0).tolist()
    return stats


def _arrow_column(values: np.ndarray, dtype: str, shape: tuple[int, ...]) -> pa.Array:
    arrow_type = pa.float32() if dtype == "float32" else pa.int64()
    if shape == (1,):
        return pa.array(np.asarray(values).reshape(-1), type=arrow_type)
    flat = pa.array(np.asarray(values).reshape(-1), type=arrow_type)
    return pa.FixedSizeListArray.from_arrays(flat, shape[0])


def info(table: ExportTable) -> dict[str, Any]:
    """The ``meta/info.json`` object."""
    n_episodes = len(table.episodes)
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": ROBOT_TYPE,
        "fps": int(table.fps),
        "total_episodes": n_episodes,
        "total_frames": len(table),
        "total_tasks": len(TASKS),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "data_path": DATA_PATH,
        "video_path": None,
        "features": {
            name: {"dtype": f.dtype, "shape": list(f.shape), "names": list(f.names) if f.names else None}
            for name, f in table.features.items()
        },
        "splits": {"train": f"0:{n_episodes}"},
    }


def _tasks_table() -> pa.Table:
    """The task strings as the pandas index ``task`` (what ``pd.read_parquet`` restores) and ``task_index``."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object", "metadata": None}
        ],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
             "metadata": None},
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }  # fmt: skip
    schema = pa.schema(
        [("task_index", pa.int64()), ("task", pa.string())], metadata={"pandas": json.dumps(pandas_meta)}
    )
    return pa.table({"task_index": np.arange(len(TASKS), dtype=np.int64), "task": list(TASKS)}, schema=schema)


def _episodes_table(table: ExportTable) -> pa.Table:
    task_index = table.columns["task_index"]
    columns: dict[str, list[Any]] = {
        "episode_index": [],
        "tasks": [],
        "length": [],
        "data/chunk_index": [],
        "data/file_index": [],
        "dataset_from_index": [],
        "dataset_to_index": [],
        "recording": [],
        "line": [],
        "case": [],
        "take": [],
        "first_window": [],
        "source": [],
        "action_source": [],
    }
    stats: dict[str, list[Any]] = {f"stats/{name}/{stat}": [] for name in table.features for stat in STAT_NAMES}
    for episode in table.episodes:
        rows = slice(episode.start, episode.stop)
        columns["episode_index"].append(episode.index)
        columns["tasks"].append([TASKS[k] for k in sorted(set(task_index[rows].tolist()))])
        columns["length"].append(episode.length)
        columns["data/chunk_index"].append(0)
        columns["data/file_index"].append(0)
        columns["dataset_from_index"].append(episode.start)
        columns["dataset_to_index"].append(episode.stop)
        for key in ("recording", "line", "case", "take", "first_window", "source", "action_source"):
            columns[key].append(getattr(episode, key))
        for name in table.features:
            for stat, value in feature_stats(table.columns[name][rows]).items():
                stats[f"stats/{name}/{stat}"].append(value)
    arrays: dict[str, Any] = dict(columns)
    for key, values in stats.items():
        arrays[key] = pa.array(values, type=pa.list_(pa.int64() if key.endswith("/count") else pa.float64()))
    arrays["meta/episodes/chunk_index"] = [0] * len(table.episodes)
    arrays["meta/episodes/file_index"] = [0] * len(table.episodes)
    return pa.table(arrays)


def data_table(table: ExportTable) -> pa.Table:
    """The frames as an Arrow table; the provenance JSON is the schema metadata ``liveline``."""
    arrays = {name: _arrow_column(table.columns[name], f.dtype, f.shape) for name, f in table.features.items()}
    return pa.table(arrays).replace_schema_metadata({METADATA_KEY: provenance_json(table.provenance)})


def dataset_card(table: ExportTable) -> str:
    """``README.md``: a Hugging Face dataset card with the provenance, the features and how to load it."""
    p = table.provenance
    lines = [
        "---",
        "tags: [LeRobot, liveline]",
        "configs:",
        "- config_name: default",
        "  data_files: data/*/*.parquet",
        "---",
        f"# {p.get('name') or 'LiveLine dataset'} ({table.rate}, {int(table.fps)} Hz)",
        "",
        "Contact-state data of a simulated dual-arm live-line cell: the line is inserted into a sleeve while an",
        "operator pushes it in x and z with the sleeve rolled by ±φ0. One episode is one continuous take",
        "(the line is re-seated at the sleeve entrance between takes); the task of a frame is its contact class.",
        "",
        f"- line types: {', '.join(p['line_types'])}",
        f"- frames: {len(table)}, episodes: {len(table.episodes)}, fps: {int(table.fps)}",
        f"- frame: {p['frame']}",
        f"- units: {', '.join(f'{k} {v}' for k, v in p['units'].items())}",
        f"- seeds: {json.dumps(p['seeds'])}",
        f"- producer code version: {p['producer_code_version']}; exporter: {p['exporter_code_version']}",
        "",
        "## Features",
        "",
        "| feature | dtype | shape | meaning |",
        "|---|---|---|---|",
    ]
    for name, f in table.features.items():
        lines.append(f"| `{name}` | {f.dtype} | {list(f.shape)} | {f.description} |")
    lines += [
        "",
        "Contact classes (`contact_class` k, `task_index` k - 1):",
        "",
        *[f"{k}. {task}" for k, task in enumerate(TASKS, start=1)],
        "",
        "## Load",
        "",
        "```python",
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset",
        'ds = LeRobotDataset(repo_id="local/liveline", root="THIS_FOLDER")',
        "```",
        "",
        "## Provenance",
        "",
        "```json",
        json.dumps(p, indent=2, ensure_ascii=False, allow_nan=False),
        "```",
        "",
    ]
    return "\n".join(lines)


def write_lerobot(table: ExportTable, root: Path) -> Path:
    """Write the folder under ``root`` (created; must be empty or absent). Returns ``root``."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    (root / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)
    pq.write_table(data_table(table), root / DATA_PATH.format(chunk_index=0, file_index=0))
    pq.write_table(_episodes_table(table), root / EPISODES_PATH.format(chunk_index=0, file_index=0))
    pq.write_table(_tasks_table(), root / "meta" / "tasks.parquet")
    stats = {name: feature_stats(table.columns[name]) for name in table.features}
    (root / "meta" / "stats.json").write_text(json.dumps(stats, indent=2, allow_nan=False), encoding="utf-8")
    (root / "meta" / "info.json").write_text(json.dumps(info(table), indent=2, allow_nan=False), encoding="utf-8")
    (root / "README.md").write_text(dataset_card(table), encoding="utf-8")
    return root


def zip_folder(root: Path, archive: Path) -> Path:
    """Zip every file under ``root`` with paths relative to it (the folder's own layout)."""
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in Path(root).rglob("*") if p.is_file()):
            zf.write(path, path.relative_to(root).as_posix())
    return archive

"""Contract of the LeRobot v3.0 export, point by point against the v3.0 layout (read from LeRobot's
``src/lerobot/datasets`` and checked with lerobot 0.7.1), without LeRobot installed."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pyarrow.parquet as pq
import pytest

from learning.classes import CLASSES, motion_of
from server.exports import build, export_bytes, write_export
from server.exports.provenance import METADATA_KEY
from tests.server.exports_probe import CASES, PROTOCOL, short_probe, traces_of

INFO_KEYS = {
    "codebase_version",
    "robot_type",
    "fps",
    "total_episodes",
    "total_frames",
    "total_tasks",
    "chunks_size",
    "data_files_size_in_mb",
    "video_files_size_in_mb",
    "data_path",
    "video_path",
    "features",
    "splits",
}
DEFAULT_FEATURES = {
    "timestamp": ("float32", [1]),
    "frame_index": ("int64", [1]),
    "episode_index": ("int64", [1]),
    "index": ("int64", [1]),
    "task_index": ("int64", [1]),
}
EPISODE_COLUMNS = {
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
    "meta/episodes/chunk_index",
    "meta/episodes/file_index",
}
STATS = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")


@pytest.fixture(scope="module", params=["frames", "raw"])
def folder(request, tmp_path_factory):
    result = short_probe()
    table = build(result.dataset, request.param, traces_of(result))
    root = tmp_path_factory.mktemp(request.param) / "lerobot"
    write_export(table, "lerobot", root, stem="x")
    return root, table, result


def test_the_folder_has_the_v3_files_and_none_of_the_v21_ones(folder):
    root, _, _ = folder
    files = {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}
    assert files == {
        "README.md",
        "meta/info.json",
        "meta/stats.json",
        "meta/tasks.parquet",
        "meta/episodes/chunk-000/file-000.parquet",
        "data/chunk-000/file-000.parquet",
    }


def test_info_json_has_lerobots_keys_and_totals(folder):
    root, table, _ = folder
    info = json.loads((root / "meta/info.json").read_text())
    assert set(info) == INFO_KEYS  # unknown keys would be dropped by LeRobot
    assert info["codebase_version"] == "v3.0"
    assert info["fps"] == int(table.fps) == (15 if table.rate == "frames" else 1000)
    assert info["total_frames"] == len(table) and info["total_episodes"] == len(table.episodes)
    assert info["total_tasks"] == 18 and info["splits"] == {"train": f"0:{len(table.episodes)}"}
    assert info["data_path"].format(chunk_index=0, file_index=0) == "data/chunk-000/file-000.parquet"
    for name, (dtype, shape) in DEFAULT_FEATURES.items():
        assert (info["features"][name]["dtype"], info["features"][name]["shape"]) == (dtype, shape)


def test_every_data_column_is_declared_with_its_dtype_shape_and_names(folder):
    root, _, _ = folder
    info = json.loads((root / "meta/info.json").read_text())
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert set(data.column_names) == set(info["features"])
    for name, feature in info["features"].items():
        column = data.column(name)
        width = column.type.list_size if hasattr(column.type, "list_size") else 1
        assert [width] == feature["shape"], name
        assert (
            str(column.type.value_type if width > 1 else column.type)
            == {"float32": "float", "int64": "int64"}[feature["dtype"]]
        )
        if feature["names"] is not None and name != "contact_class":
            assert len(feature["names"]) == feature["shape"][0], name
    assert info["features"]["action"]["dtype"] == "float32"
    assert info["features"]["contact_class"]["names"] == [motion_of(k).describe() for k in CLASSES]


def test_timestamps_are_exactly_frame_index_over_fps(folder):
    root, table, _ = folder
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    frame_index = data.column("frame_index").to_numpy()
    timestamp = data.column("timestamp").to_numpy()
    assert np.array_equal(timestamp, (frame_index / table.fps).astype(np.float32))
    episode = data.column("episode_index").to_numpy()
    starts = np.flatnonzero(np.r_[True, np.diff(episode) != 0])
    assert np.all(frame_index[starts] == 0)
    assert np.all(np.diff(frame_index)[np.diff(episode) == 0] == 1)
    assert np.array_equal(data.column("index").to_numpy(), np.arange(len(table)))


def test_tasks_parquet_has_the_task_string_as_the_pandas_index(folder):
    root, _, _ = folder
    tasks = pq.read_table(root / "meta/tasks.parquet")
    pandas_meta = json.loads(tasks.schema.metadata[b"pandas"])
    assert pandas_meta["index_columns"] == ["task"]
    assert tasks.column("task_index").to_pylist() == list(range(18))
    assert tasks.column("task").to_pylist() == [motion_of(k).describe() for k in CLASSES]


def test_episodes_parquet_indexes_the_data_and_holds_per_episode_stats(folder):
    root, table, _ = folder
    info = json.loads((root / "meta/info.json").read_text())
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert set(episodes[0]) >= EPISODE_COLUMNS
    for feature in info["features"]:
        assert {f"stats/{feature}/{s}" for s in STATS} <= set(episodes[0]), feature
    task_strings = pq.read_table(root / "meta/tasks.parquet").column("task").to_pylist()
    previous_stop = 0
    for i, episode in enumerate(episodes):
        assert episode["episode_index"] == i and episode["dataset_from_index"] == previous_stop
        start, stop = episode["dataset_from_index"], episode["dataset_to_index"]
        assert stop - start == episode["length"] > 0
        rows = data.slice(start, stop - start)
        assert set(rows.column("episode_index").to_pylist()) == {i}
        assert episode["tasks"] == sorted({task_strings[k] for k in rows.column("task_index").to_pylist()})
        state = np.array(rows.column("observation.state").to_pylist())
        assert np.allclose(episode["stats/observation.state/mean"], state.mean(0), rtol=1e-6, atol=1e-9)
        assert episode["stats/observation.state/count"] == [len(state)]
        previous_stop = stop
    assert previous_stop == len(table)


def test_stats_json_has_every_stat_of_every_feature(folder):
    root, table, _ = folder
    stats = json.loads((root / "meta/stats.json").read_text())
    assert set(stats) == set(table.features)
    for feature, values in stats.items():
        assert set(values) == set(STATS), feature
        assert values["count"] == [len(table)]
        assert all(lo <= med <= hi for lo, med, hi in zip(values["min"], values["q50"], values["max"], strict=True))


def test_one_episode_is_one_take_with_case_and_take_as_metadata(folder):
    root, table, result = folder
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    by_case = {r.case: r for r in result.recordings}
    assert {e["case"] for e in episodes} == set(CASES)
    for case, recording in by_case.items():
        takes = [e["take"] for e in episodes if e["case"] == case]
        assert takes == sorted(set(takes))  # each take is one episode, in order
        if table.rate == "frames":
            assert takes == sorted(set(recording.take.tolist()))
            lengths = [e["length"] for e in episodes if e["case"] == case]
            assert lengths == [int(np.sum(recording.take == t)) for t in takes]
        else:
            assert takes == sorted(set(recording.trace["take"].astype(int).tolist()))
    assert len(episodes) > len(CASES)  # several re-seats per case: takes are not glued together


def test_the_action_is_the_commanded_motion_not_the_class(folder):
    root, table, result = folder
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    action = np.array(data.column("action").to_pylist())
    if table.rate == "frames":
        recorded = np.concatenate([np.column_stack([r.motion_mm, r.roll_deg]) for r in result.recordings])
        assert action.shape == (len(table), 3)
        assert np.allclose(action, recorded, atol=1e-5)
    else:
        assert action.shape == (len(table), 4)
        roll = np.concatenate([np.degrees(r.trace["sleeve_roll_rad"]) for r in result.recordings])
        assert np.allclose(action[:, 3], roll, atol=1e-5)
        assert np.allclose(abs(roll), PROTOCOL.sleeve_roll_deg)


def test_the_card_and_the_data_file_carry_the_provenance(folder):
    root, table, _ = folder
    card = (root / "README.md").read_text()
    assert "paper frame" in card and "line types: A" in card and '"seed": 3' in card
    meta = pq.read_table(root / "data/chunk-000/file-000.parquet").schema.metadata
    provenance = json.loads(meta[METADATA_KEY.encode()])
    assert provenance["line_types"] == ["A"] and provenance["seeds"] == {"seed": 3}
    assert provenance["protocol"]["duration_s"] == PROTOCOL.duration_s and provenance["protocol_stored"]
    assert provenance["units"]["force"] == "N" and provenance["rate"] == table.rate


def test_the_zip_holds_the_same_folder(folder):
    root, table, _ = folder
    with zipfile.ZipFile(io.BytesIO(export_bytes(table, "lerobot", stem="x"))) as zf:
        names = set(zf.namelist())
        assert names == {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}
        assert zf.read("meta/info.json") == (root / "meta/info.json").read_bytes()


def test_a_dataset_without_traces_exports_frames_with_the_nominal_command_and_refuses_raw():
    result = short_probe()
    table = build(result.dataset, "frames")
    assert {e.action_source for e in table.episodes} == {"nominal"}
    first = table.columns["action"][0]
    case = result.recordings[0].case
    assert first.tolist() == [*PROTOCOL.case(case).push_mm, PROTOCOL.case(case).sleeve_roll_deg]
    # the window grid alone finds the same takes as the recorder
    assert [e.take for e in table.episodes] == [
        e.take for e in build(result.dataset, "frames", traces_of(result)).episodes
    ]
    with pytest.raises(Exception) as excinfo:
        build(result.dataset, "raw")
    assert getattr(excinfo.value, "field", None) == "rate"

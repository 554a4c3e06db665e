"""HDF5 (robomimic layout), Parquet and CSV exports: a reader written from the published layouts gets the
data back, the 1 kHz record round-trips, and each file carries the provenance."""

from __future__ import annotations

import csv
import json

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learning.classes import motion_of
from server.errors import Invalid
from server.exports import build, export_bytes, write_export
from server.exports.provenance import METADATA_KEY
from server.exports.record import _takes_from_grid, _window_end
from tests.server.exports_probe import CASES, short_probe, traces_of


def robomimic_demos(path):
    """A robomimic-style reader from the published layout: (env_args, [(name, obs, actions, dones)]), train/valid."""
    with h5py.File(path, "r") as f:
        env_args = json.loads(f["data"].attrs["env_args"])
        demos = []
        for name in sorted(f["data"], key=lambda n: int(n.split("_")[1])):
            group = f["data"][name]
            n = int(group.attrs["num_samples"])
            obs = {key: group["obs"][key][()] for key in group["obs"]}
            assert all(len(v) == n for v in obs.values())
            demos.append((name, obs, group["actions"][()], group["dones"][()], dict(group.attrs)))
        masks = {key: [m.decode() for m in f["mask"][key][()]] for key in f["mask"]}
    return env_args, demos, masks


@pytest.mark.parametrize("rate", ["frames", "raw"])
def test_hdf5_demos_read_back_with_a_robomimic_reader(rate, tmp_path):
    result = short_probe()
    table = build(result.dataset, rate, traces_of(result))
    (path,) = write_export(table, "hdf5", tmp_path, stem="probe")
    env_args, demos, masks = robomimic_demos(path)
    assert env_args["env_name"] == "liveline_dual_arm_sim" and env_args["env_kwargs"]["rate"] == rate
    assert len(demos) == len(table.episodes)
    assert sorted(masks["train"] + masks["valid"]) == sorted(name for name, *_ in demos)
    assert not set(masks["train"]) & set(masks["valid"])
    state = np.concatenate([obs["state"] for _, obs, *_ in demos])
    actions = np.concatenate([a for _, _, a, _, _ in demos])
    assert np.array_equal(state, table.columns["observation.state"])
    assert np.array_equal(actions, table.columns["action"].astype(np.float64))
    for (_, _, _, dones, attrs), episode in zip(demos, table.episodes, strict=True):
        assert dones[-1] == 1 and dones[:-1].sum() == 0
        assert (attrs["case"], attrs["take"], attrs["recording"]) == (episode.case, episode.take, episode.recording)


def test_the_1khz_record_round_trips_through_hdf5(tmp_path):
    result = short_probe()
    table = build(result.dataset, "raw", traces_of(result))
    (path,) = write_export(table, "hdf5", tmp_path, stem="raw")
    _, demos, _ = robomimic_demos(path)
    state = np.concatenate([obs["state"] for _, obs, *_ in demos])
    wrench = np.concatenate([r.trace["wrench"] for r in result.recordings])
    tip_mm = np.concatenate([r.trace["tip_pos_m"] for r in result.recordings]) * 1000.0
    depth_mm = np.concatenate([r.trace["insertion_depth_m"] for r in result.recordings]) * 1000.0
    assert np.array_equal(state[:, :6], wrench.astype(np.float32))  # all six axes, My included
    assert np.array_equal(state[:, 6:9], tip_mm.astype(np.float32))
    assert np.array_equal(state[:, 9], depth_mm.astype(np.float32))
    command = np.concatenate([r.trace["line_offset_m"] for r in result.recordings]) * 1000.0
    actions = np.concatenate([a for _, _, a, _, _ in demos])
    assert np.array_equal(actions[:, :3], command.astype(np.float32).astype(np.float64))
    times = np.concatenate([obs["time_in_recording_s"] for _, obs, *_ in demos])
    assert np.array_equal(times, np.concatenate([r.trace["time_s"] for r in result.recordings]).astype(np.float32))


def test_parquet_carries_the_provenance_and_one_column_per_axis(tmp_path):
    result = short_probe()
    table = build(result.dataset, "frames", traces_of(result))
    (path,) = write_export(table, "parquet", tmp_path, stem="probe")
    read = pq.read_table(path)
    provenance = json.loads(read.schema.metadata[METADATA_KEY.encode()])
    assert provenance["line_types"] == ["A"] and provenance["dataset_meta"]["seed"] == 3
    assert "paper frame" in provenance["frame"]
    assert np.array_equal(read.column("Fx_N").to_numpy(), table.columns["observation.state"][:, 0])
    assert np.array_equal(read.column("sleeve_roll_deg").to_numpy(), table.columns["action"][:, 2])
    assert set(read.column("contact_class_name").to_pylist()) == {motion_of(c).describe() for c in CASES}


def test_csv_has_a_sidecar_with_every_column_and_the_provenance(tmp_path):
    result = short_probe()
    table = build(result.dataset, "frames", traces_of(result))
    paths = write_export(table, "csv", tmp_path, stem="probe")
    assert [p.name for p in paths] == ["probe.csv", "probe.csv-metadata.json"]
    with paths[0].open(newline="") as handle:
        rows = list(csv.reader(handle))
    sidecar = json.loads(paths[1].read_text())
    assert [c["name"] for c in sidecar["tableSchema"]["columns"]] == rows[0]
    assert len(rows) == len(table) + 1 and sidecar[METADATA_KEY]["n_samples"] == len(result.dataset)
    assert json.loads(export_bytes(table, "csv-metadata", stem="probe")) == sidecar


def test_an_unknown_format_names_the_field():
    table = build(short_probe().dataset, "frames")
    with pytest.raises(Invalid) as excinfo:
        export_bytes(table, "xlsx", stem="x")
    assert excinfo.value.field == "format" and "lerobot" in excinfo.value.allowed


@given(
    takes=st.lists(
        st.tuples(st.integers(1, 40), st.integers(0, 65)),  # windows in the take, steps left over at its end
        min_size=1,
        max_size=8,
    ),
    ratio=st.sampled_from([1000 / 15, 1000 / 30, 50.0]),
)
def test_the_window_grid_finds_takes_that_end_two_or_more_steps_past_a_window_boundary(takes, ratio):
    ends, truth, clock = [], [], 0
    for number, (windows, spare) in enumerate(takes):
        # 0 or 1 step past a window boundary the next take's first window lands on this take's grid
        leftover = 2 + spare % (int(_window_end(0, ratio)) - 2)
        ends += (clock + _window_end(np.arange(windows), ratio)).tolist()
        truth += [number] * windows
        clock += int(_window_end(windows - 1, ratio)) + leftover
    take, window = _takes_from_grid(np.array(ends), ratio)
    assert take.tolist() == truth
    assert window.tolist() == [j for windows, _ in takes for j in range(windows)]

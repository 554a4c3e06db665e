"""The 15 Hz frame table's grouping and nominal actions, against the per-row definitions they replace."""

from __future__ import annotations

import numpy as np

from learning.classes import motion_of
from learning.dataset import Dataset
from server.exports.record import _nominal_action, _recording_groups, build_frames
from sim.protocol import ProbeProtocol


def _reference_groups(dataset: Dataset) -> list[tuple[str, np.ndarray]]:
    """Recordings in order of first appearance, each one's rows stably sorted by time (the definition)."""
    groups = []
    for recording in dict.fromkeys(dataset.recording.tolist()):
        rows = np.flatnonzero(dataset.recording == recording)
        groups.append((recording, rows[np.argsort(dataset.time_s[rows], kind="stable")]))
    return groups


def test_recording_groups_keep_first_appearance_order_and_stable_time_order():
    rng = np.random.default_rng(3)
    n = 400
    recording = rng.choice(["r_z", "r_a", "r_m", "r_b"], size=n)  # interleaved, not in sorted order
    time_s = rng.integers(0, 20, size=n) / 15.0  # many equal times: ties must keep row order
    y = rng.integers(1, 19, size=n)
    dataset = Dataset.from_arrays(np.zeros((n, 5)), y, line="A", recording=recording, case=y, time_s=time_s)
    got, expected = _recording_groups(dataset), _reference_groups(dataset)
    assert [r for r, _ in got] == [r for r, _ in expected]
    for (_, rows), (_, want) in zip(got, expected, strict=True):
        assert np.array_equal(rows, want)


def test_nominal_action_is_each_class_motion_scaled():
    protocol = ProbeProtocol()
    labels = np.array([18, 1, 7, 7, 12])
    scale = np.array([protocol.push_amplitude_mm, protocol.push_amplitude_mm, protocol.sleeve_roll_deg])
    expected = np.array([np.asarray(motion_of(int(k)), dtype=np.float64) * scale for k in labels])
    assert np.array_equal(_nominal_action(labels, protocol), expected)


def test_frame_and_episode_indices_restart_per_episode():
    # r1: two takes of 3 windows (a gap in the 15 Hz clock starts a new take); r2: every sample at t = 0,
    # so each is its own episode.
    time_s = np.array([1, 2, 3, 10, 11, 12, 0, 0, 0], dtype=np.float64) / 15.0
    recording = ["r1"] * 6 + ["r2"] * 3
    y = np.full(9, 4)
    dataset = Dataset.from_arrays(np.zeros((9, 5)), y, line="A", recording=recording, case=y, time_s=time_s)
    table = build_frames(dataset)
    lengths = [e.length for e in table.episodes]
    assert lengths == [3, 3, 1, 1, 1]
    assert table.columns["episode_index"].tolist() == [0, 0, 0, 1, 1, 1, 2, 3, 4]
    assert table.columns["frame_index"].tolist() == [0, 1, 2, 0, 1, 2, 0, 0, 0]


def test_a_virtual_recording_is_one_episode_per_class_holding_that_class_only():
    rng = np.random.default_rng(5)
    y = rng.integers(1, 19, size=300)
    X = rng.normal(size=(300, 5))
    dataset = Dataset.from_arrays(X, y, line="B", recording="virtual-B", case=0, time_s=0.0, source="virtual")
    table = build_frames(dataset)
    classes = sorted(set(y.tolist()))
    assert len(table.episodes) == len(classes)
    for episode, label in zip(table.episodes, classes, strict=True):
        rows = table.dataset_rows[episode.start : episode.stop]
        assert set(dataset.y[rows].tolist()) == {label} and episode.take == label
        assert np.array_equal(rows, np.flatnonzero(y == label))  # the recording's order within a class
        assert table.columns["frame_index"][episode.start : episode.stop].tolist() == list(range(episode.length))
    assert sorted(table.dataset_rows.tolist()) == list(range(300))  # every sample exported once

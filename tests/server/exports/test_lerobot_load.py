"""The LeRobot export loads in LeRobot itself and in Rerun's LeRobot reader. Both need Python >= 3.12
(lerobot >= 0.6 also torch), so each runs in its own interpreter: ``LIVELINE_LEROBOT_PYTHON=/path/to/python``
(with ``lerobot[dataset]``) and ``LIVELINE_RERUN_PYTHON=/path/to/python`` (with ``rerun-sdk`` >= 0.46)
enable them."""

from __future__ import annotations

import json
import os
import subprocess
import textwrap

import numpy as np
import pytest

from learning.classes import motion_of
from server.exports import build, write_export
from server.workflows.probe import record_probe
from sim.catalog import get_line
from sim.protocol import ProbeProtocol

LEROBOT_PYTHON = os.environ.get("LIVELINE_LEROBOT_PYTHON", "")
RERUN_PYTHON = os.environ.get("LIVELINE_RERUN_PYTHON", "")

LOADER = textwrap.dedent(
    """
    import json, sys
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.datasets.dataset_tools import delete_episodes

    root, edited, probe = sys.argv[1], sys.argv[2], int(sys.argv[3])
    ds = LeRobotDataset(repo_id="local/x", root=root)
    fps = ds.meta.fps
    windowed = LeRobotDataset(
        repo_id="local/x", root=root,
        delta_timestamps={"observation.state": [-2 / fps, -1 / fps, 0.0], "action": [0.0, 1 / fps]},
    )
    window = windowed[probe]
    kept = delete_episodes(ds, episode_indices=[0, 2], output_dir=edited, repo_id="local/x_edited")
    first = ds[0]
    print(json.dumps({
        "fps": fps,
        "num_frames": ds.num_frames,
        "num_episodes": ds.num_episodes,
        "state0": first["observation.state"].tolist(),
        "action0": first["action"].tolist(),
        "action_dtype": str(first["action"].dtype),
        "task0": first["task"],
        "contact_class0": int(first["contact_class"]),
        "window_state": window["observation.state"].tolist(),
        "window_action": window["action"].tolist(),
        "window_pad": window["observation.state_is_pad"].tolist(),
        "kept_episodes": kept.num_episodes,
        "kept_frames": kept.num_frames,
        "kept_first_state": kept[0]["observation.state"].tolist(),
    }))
    """
)


RERUN_LOADER = textwrap.dedent(
    """
    import json, sys
    import rerun.experimental as rx

    reader = rx.LeRobotReader(sys.argv[1])
    episode = int(sys.argv[2])
    series = {}
    for chunk in reader.stream(episode).to_chunks():
        batch = chunk.to_record_batch().to_pydict()
        entity = str(chunk.entity_path)
        if "Scalars:scalars" in batch:
            series[entity] = batch["Scalars:scalars"]
        elif "TextDocument:text" in batch:
            series[entity] = batch["TextDocument:text"]
        elif "SeriesLines:names" in batch:
            series[entity + ":names"] = batch["SeriesLines:names"][0]
    print(json.dumps({"episodes": len(reader.episodes()), "series": series}))
    """
)


def _interpreter(path: str, variable: str, needs: str) -> str:
    if not path:
        print(f"skipping: {variable} is not set (an interpreter with {needs})")
        pytest.skip(f"{variable} is not set (an interpreter with {needs})")
    return path


@pytest.fixture(scope="module")
def lerobot_python() -> str:
    return _interpreter(LEROBOT_PYTHON, "LIVELINE_LEROBOT_PYTHON", "lerobot[dataset] >= 0.6")


@pytest.fixture(scope="module")
def rerun_python() -> str:
    return _interpreter(RERUN_PYTHON, "LIVELINE_RERUN_PYTHON", "rerun-sdk >= 0.46")


@pytest.fixture(scope="module")
def probe():
    # all 18 cases, 2 s each: several takes per case, under a minute to record
    return record_probe(get_line("A"), seed=0, protocol=ProbeProtocol(duration_s=2.0), trace_cases=tuple(range(1, 19)))


@pytest.mark.parametrize("rate", ["frames", "raw"])
def test_lerobot_loads_the_export_queries_time_offsets_and_deletes_episodes(lerobot_python, probe, rate, tmp_path):
    traces = {r.recording_id: r.trace for r in probe.recordings}
    table = build(probe.dataset, rate, traces)
    root = tmp_path / "lerobot"
    write_export(table, "lerobot", root, stem="probe")
    episode = table.episodes[1]
    row = episode.start + 2  # two frames into an episode: the window needs no padding
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_LEROBOT_HOME=str(tmp_path / "home"))
    done = subprocess.run(
        [lerobot_python, "-c", LOADER, str(root), str(tmp_path / "edited"), str(row)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    state, action = table.columns["observation.state"], table.columns["action"]
    assert got["fps"] == table.fps and got["num_frames"] == len(table) and got["num_episodes"] == len(table.episodes)
    assert np.array_equal(np.float32(got["state0"]), state[0])
    assert got["action_dtype"] == "torch.float32" and np.array_equal(np.float32(got["action0"]), action[0])
    assert got["task0"] == motion_of(int(table.columns["contact_class"][0])).describe()
    assert got["contact_class0"] == int(table.columns["contact_class"][0])
    assert got["window_pad"] == [False, False, False]
    assert np.array_equal(np.float32(got["window_state"]), state[row - 2 : row + 1])
    assert np.array_equal(np.float32(got["window_action"]), action[row : row + 2])
    dropped = table.episodes[0].length + table.episodes[2].length
    assert got["kept_episodes"] == len(table.episodes) - 2 and got["kept_frames"] == len(table) - dropped
    assert np.array_equal(np.float32(got["kept_first_state"]), state[table.episodes[1].start])


def test_rerun_reads_every_episode_with_its_values_names_and_tasks(rerun_python, probe, tmp_path):
    table = build(probe.dataset, "frames", {})
    root = tmp_path / "lerobot"
    write_export(table, "lerobot", root, stem="probe")
    episode = table.episodes[1]
    done = subprocess.run(
        [rerun_python, "-c", RERUN_LOADER, str(root), "1"],
        capture_output=True,
        text=True,
        env=dict(os.environ, RUST_LOG="error"),
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    rows = slice(episode.start, episode.stop)
    assert got["episodes"] == len(table.episodes)
    for key in ("observation.state", "action"):
        assert np.array_equal(np.float32(got["series"][f"/{key}"]), table.columns[key][rows])
        assert got["series"][f"/{key}:names"] == list(table.features[key].names or ())
    classes = table.columns["contact_class"][rows]
    assert got["series"]["/task"] == [[motion_of(int(c)).describe()] for c in classes]

"""An HDF5 file in robomimic's dataset layout, one demo per episode (one continuous take).

Layout::

    data                      attrs: total (frames), env_args (JSON: env_name, type, env_kwargs = provenance),
                              liveline (the provenance JSON), fps, rate
    data/demo_<i>             attrs: num_samples, recording, line, case, take, first_window, source,
                              action_source
    data/demo_<i>/obs/<key>   one dataset per observation feature (``observation.state`` → ``state``) and
                              ``contact_class``, ``label_audit_flagged`` when present, ``time_in_recording_s``
    data/demo_<i>/actions     (num_samples, action dim) float64
    data/demo_<i>/rewards     (num_samples,) 0 (a probe take has no task reward)
    data/demo_<i>/dones       (num_samples,) 0, and 1 on the last frame
    data/demo_<i>/states      (num_samples, state dim) the observation state (no simulator state is exported)
    mask/train, mask/valid    demo names (bytes); every tenth demo is held out for validation

Observations keep the table's dtypes (float32, int64), so a read returns exactly the exported values.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from server.exports.lerobot import ROBOT_TYPE
from server.exports.provenance import METADATA_KEY, provenance_json
from server.exports.record import ExportTable

#: One demo in this many goes to ``mask/valid``.
VALID_EVERY = 10
_OBS_SKIP = ("action", "timestamp", "frame_index", "episode_index", "index", "task_index")


def obs_key(feature: str) -> str:
    """robomimic observation key of a feature (``observation.state`` → ``state``)."""
    return feature.removeprefix("observation.")


def write_robomimic(table: ExportTable, path: Path) -> Path:
    """Write ``table`` to the HDF5 file ``path`` (overwritten). Returns ``path``."""
    path = Path(path)
    names = [f"demo_{episode.index}" for episode in table.episodes]
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["total"] = len(table)
        data.attrs["fps"] = table.fps
        data.attrs["rate"] = table.rate
        data.attrs[METADATA_KEY] = provenance_json(table.provenance)
        data.attrs["env_args"] = json.dumps(
            {"env_name": ROBOT_TYPE, "type": 0, "env_kwargs": table.provenance}, allow_nan=False
        )
        for name, episode in zip(names, table.episodes, strict=True):
            rows = slice(episode.start, episode.stop)
            demo = data.create_group(name)
            demo.attrs["num_samples"] = episode.length
            for key in ("recording", "line", "case", "take", "first_window", "source", "action_source"):
                demo.attrs[key] = getattr(episode, key)
            obs = demo.create_group("obs")
            for feature in table.features:
                if feature not in _OBS_SKIP:
                    obs.create_dataset(obs_key(feature), data=np.asarray(table.columns[feature][rows]))
            state = np.asarray(table.columns["observation.state"][rows], dtype=np.float64)
            demo.create_dataset("actions", data=np.asarray(table.columns["action"][rows], dtype=np.float64))
            demo.create_dataset("states", data=state)
            dones = np.zeros(episode.length, dtype=np.int64)
            dones[-1] = 1
            demo.create_dataset("dones", data=dones)
            demo.create_dataset("rewards", data=np.zeros(episode.length, dtype=np.float64))
        mask = f.create_group("mask")
        valid = [n for i, n in enumerate(names) if i % VALID_EVERY == VALID_EVERY - 1]
        train = [n for n in names if n not in set(valid)]
        mask.create_dataset("train", data=np.array(train, dtype="S"))
        mask.create_dataset("valid", data=np.array(valid, dtype="S"))
    return path

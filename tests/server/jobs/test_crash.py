"""Crash test: `liveline serve` is SIGKILLed while a training job and a probe recording run, then restarted.

After the restart: ``PRAGMA integrity_check`` is ok, both jobs are failed with the reason (none stays
running), every take is complete or marked incomplete, and every artifact file opens and matches its
checksum. The server runs as a real subprocess on 127.0.0.1 with a temporary LIVELINE_DATA_DIR; its whole
process group is killed, so nothing survives the test.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
from pathlib import Path

import httpx
import numpy as np
import pyarrow.parquet as pq
import pytest

from learning.dataset import Dataset
from server.settings import SQLITE_FILE_NAME
from tests.wait import wait_until

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("server-process")]

LIVELINE = Path(sys.executable).with_name("liveline")
ROOT = Path(__file__).resolve().parents[3]
STARTUP_TIMEOUT_S = 90
TERMINAL = {"succeeded", "failed", "cancelled"}


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Server:
    """``liveline serve`` in its own session (so SIGKILL of the group takes its children too)."""

    def __init__(self, data_dir: Path, log: Path) -> None:
        self.data_dir = data_dir
        self.port = free_port()
        self.log = log
        self.proc: subprocess.Popen | None = None
        self.url = f"http://127.0.0.1:{self.port}"

    def start(self) -> httpx.Client:
        # Threads executor: the crash must take the job runners with it, and no worker pool is left behind.
        env = {**os.environ, "LIVELINE_DATA_DIR": str(self.data_dir), "LIVELINE_DASK_SCHEDULER": "threads"}
        env.pop("LIVELINE_DATABASE_URL", None)
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(
                [str(LIVELINE), "serve", "--no-studio", "--host", "127.0.0.1", "--port", str(self.port)],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                cwd=ROOT,
                start_new_session=True,
            )
        client = httpx.Client(base_url=self.url, timeout=30)

        def healthy() -> bool:
            if self.proc.poll() is not None:
                pytest.fail(f"server exited with {self.proc.returncode}: {self.log.read_text()[-2000:]}")
            try:
                return client.get("/api/health").status_code == 200
            except httpx.TransportError:
                return False

        wait_until(healthy, timeout_s=STARTUP_TIMEOUT_S, interval_s=0.2, what="the server to answer /api/health")
        return client

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)


def upload_dataset(client: httpx.Client, tmp_path: Path) -> str:
    """A synthetic labelled dataset large enough that 2000 LVQ epochs take many seconds."""
    rng = np.random.default_rng(5)
    y = np.repeat(np.arange(1, 19), 2500)
    X = rng.normal(size=(y.size, 5)) + y[:, None] * 0.1
    dataset = Dataset.from_arrays(
        X, y, line="A", recording="synthetic", case=y, time_s=np.arange(y.size) / 15.0, meta={"name": "crash-test"}
    )
    dataset.save(tmp_path / "upload")
    body = {
        "npz_base64": base64.b64encode((tmp_path / "upload.npz").read_bytes()).decode(),
        "manifest": json.loads((tmp_path / "upload.json").read_text()),
        "name": "crash-test",
    }
    response = client.post("/api/datasets/upload", json=body)
    assert response.status_code == 201, response.text
    return response.json()["id"]


def wait_running(client: httpx.Client, job_ids: list[str], timeout_s: float = 60) -> None:
    def all_running() -> bool:
        states = {job_id: client.get(f"/api/jobs/{job_id}").json()["state"] for job_id in job_ids}
        assert not TERMINAL & set(states.values()), f"a job ended before the crash: {states}"
        return set(states.values()) == {"running"}

    wait_until(all_running, timeout_s=timeout_s, interval_s=0.1, what=f"jobs {job_ids} to run")


def open_artifact(path: Path) -> None:
    """Read the file in the format its suffix names (npz without pickle, JSON, Parquet, PNG)."""
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as npz:
            for name in npz.files:
                npz[name]
    elif path.suffix == ".json":
        json.loads(path.read_text())
    elif path.suffix == ".parquet":
        pq.read_table(path)
    elif path.suffix == ".png":
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    else:
        assert path.stat().st_size >= 0


def test_kill_9_mid_job_leaves_a_consistent_store(tmp_path):
    data_dir = tmp_path / "data"
    server = Server(data_dir, tmp_path / "server.log")
    try:
        client = server.start()
        dataset_id = upload_dataset(client, tmp_path)
        training = client.post(
            "/api/training-jobs", json={"dataset_ids": [dataset_id], "epochs": 2000, "n_prototypes": 60, "seed": 1}
        )
        assert training.status_code == 202, training.text
        recording = client.post("/api/recordings", json={"line": "A", "cases": [1, 2, 3], "seed": 0})
        assert recording.status_code == 202, recording.text
        job_ids = [training.json()["id"], recording.json()["id"]]
        wait_running(client, job_ids)
        # The crash must hit a take in progress: wait until the recording job has opened one.
        wait_until(lambda: client.get("/api/recordings").json()["items"], timeout_s=60, what="the first take")
        server.kill()
        client.close()

        client = server.start()  # same data dir: the reconciler runs at start-up
        for job_id in job_ids:
            job = client.get(f"/api/jobs/{job_id}").json()
            assert job["state"] == "failed", job
            assert "crashed or was killed" in job["error"], job["error"]
        assert client.get("/api/jobs", params={"state": "running"}).json()["total"] == 0
        takes = client.get("/api/recordings").json()["items"]
        assert takes, "the recording job never created a take"
        assert {take["status"] for take in takes} <= {"complete", "incomplete"}
        client.close()
    finally:
        server.kill()

    database = data_dir / SQLITE_FILE_NAME
    with sqlite3.connect(database) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        artifacts = conn.execute("SELECT relpath, size_bytes, sha256 FROM artifacts").fetchall()
        statuses = {row[0] for row in conn.execute("SELECT status FROM recordings")}
    assert statuses <= {"complete", "incomplete"}
    assert artifacts, "the dataset upload should have stored an artifact"
    from server.storage import sha256_file

    for relpath, size_bytes, sha256 in artifacts:
        path = data_dir / "artifacts" / relpath
        assert path.is_file() and path.stat().st_size == size_bytes, relpath
        assert sha256_file(path) == sha256, relpath
        open_artifact(path)

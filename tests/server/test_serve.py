"""``liveline serve`` as a real process: upgrades the database, answers on 127.0.0.1, stops on SIGINT."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import httpx

from server.db.migrate import current_revision, head_revision
from server.db.session import Database


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_upgrades_and_answers(tmp_path):
    port = _free_port()
    env = dict(os.environ, LIVELINE_DATA_DIR=str(tmp_path / "data"), LIVELINE_DASK_SCHEDULER="threads")
    env.pop("LIVELINE_API_TOKEN", None)
    env.pop("LIVELINE_DATABASE_URL", None)
    command = [sys.executable, "-c", "import sys; from server.cli import main; sys.exit(main())"]
    process = subprocess.Popen(
        command + ["serve", "--port", str(port), "--no-studio"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 90
        health = None
        while time.monotonic() < deadline and process.poll() is None:
            try:
                health = httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).json()
                break
            except httpx.HTTPError:
                time.sleep(0.3)
        assert health is not None, process.stderr.read()
        assert (health["status"], health["database"], health["jobs_running"]) == ("ok", "sqlite", 0), health
        assert health["database_writable"] == health["storage_writable"] == "ok", health
        assert httpx.get(f"http://127.0.0.1:{port}/api/line-types").json()["total"] == 18
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
    db = Database(f"sqlite:///{tmp_path / 'data' / 'liveline.sqlite3'}")
    assert current_revision(db.engine) == head_revision()
    db.dispose()

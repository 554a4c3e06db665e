"""Fixtures for the SERVER tests: services and an app on a temporary SQLite (never ./data).

Jobs run on the in-process thread executor
(``LIVELINE_DASK_SCHEDULER=threads``) so no Dask cluster starts.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from learning.dataset import Dataset
from server.services import Services
from server.settings import Settings


def make_settings(tmp_path: Path, **overrides) -> Settings:
    """Settings on ``tmp_path`` that ignore the developer's LIVELINE_* environment."""
    values = {
        "data_dir": tmp_path / "data",
        "dask_scheduler": "threads",
        "database_url": "",
        "api_token": "",
        "cors_origins": [],
        "allowed_hosts": ["testserver"],  # the Host name Starlette's TestClient sends
        **overrides,
    }
    return Settings(_env_file=None, **values)


def synthetic_dataset(*, per_class: int = 12, seed: int = 0, line: str = "A") -> Dataset:
    """Separable 18-class features: class k has its own mean force direction (N, N·m)."""
    rng = np.random.default_rng(seed)
    centres = rng.normal(0.0, 5.0, size=(18, 5))
    y = np.repeat(np.arange(1, 19), per_class)
    X = centres[y - 1] + rng.normal(0.0, 0.2, size=(len(y), 5))
    from sim.catalog import builtin_lines

    return Dataset.from_arrays(
        X,
        y,
        line=line,
        recording=np.repeat([f"rec{k}" for k in range(1, 19)], per_class),
        case=y,
        time_s=np.tile(np.arange(per_class) / 15.0, 18),
        meta={"name": "synthetic", "line": builtin_lines()[line].to_dict()},
    )


def wait_job(services: Services, job_id: str, timeout_s: float = 120.0):
    info = services.jobs.wait(job_id, timeout_s=timeout_s)
    assert info.terminal, info
    return info


def wait_http_job(client: TestClient, job_id: str, timeout_s: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["state"] in ("succeeded", "failed", "cancelled"):
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish in {timeout_s} s")

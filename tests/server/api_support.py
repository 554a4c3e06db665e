"""Fixtures for the SERVER tests: services and an app on a temporary SQLite (never ./data).

Jobs run on the in-process thread executor
(``LIVELINE_DASK_SCHEDULER=threads``) so no Dask cluster starts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from learning.dataset import Dataset
from server.services import Services
from server.settings import Settings
from tests.wait import wait_until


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
    def finished() -> dict | None:
        job = client.get(f"/api/jobs/{job_id}").json()
        return job if job["state"] in ("succeeded", "failed", "cancelled") else None

    return wait_until(finished, timeout_s=timeout_s, what=f"job {job_id} to finish")


#: A 20 mm sleeve: the shortest insertion and probe budget, for tests that run whole experiments.
SHORT_LINE: dict[str, float | str] = {
    "name": "short",
    "outer_diameter_mm": 8.0,
    "bending_stiffness_Nm2": 0.5,
    "linear_density_kg_m": 0.2,
    "friction": 0.3,
    "clearance_mm": 1.0,
    "sleeve_length_mm": 20.0,
}
#: A probe protocol of 1 s per case (ProbeProtocol fields), for tests that probe every case.
TINY_PROTOCOL = {"duration_s": 1.0, "ramp_s": 0.2, "max_take_s": 2.0}

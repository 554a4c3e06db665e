"""A real, small, reproducible task for executor tests, importable by Dask worker processes.

Workers import it as ``tests.server.jobs.sweep_tasks`` (the tests put the repository root on their
PYTHONPATH). Each execution leaves a marker file when it starts and another when it finishes, so a
test can tell how often, and where, a task ran, and which executions are still running.
"""

from __future__ import annotations

import os
import time
import uuid
from pathlib import Path

import numpy as np


def seeded_run(*, seed: int, n: int, delay_s: float = 0.0, marker_dir: str | None = None) -> dict:
    """Sum of ``n`` standard normals drawn with ``seed`` (after ``delay_s`` of pretend work).

    Returns ``{"seed", "value", "pid"}``; ``value`` depends on ``seed`` and ``n`` only.
    """
    marker = None if marker_dir is None else Path(marker_dir, f"{seed}-{os.getpid()}-{uuid.uuid4().hex[:6]}")
    if marker is not None:
        marker.touch()
    if delay_s:
        time.sleep(delay_s)
    value = float(np.random.default_rng(seed).standard_normal(n).sum())
    if marker is not None:
        marker.with_suffix(".done").touch()
    return {"seed": seed, "value": value, "pid": os.getpid()}

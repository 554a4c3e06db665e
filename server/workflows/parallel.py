"""Fan independent simulation tasks out over processes (spawn), with a tqdm bar on stderr.

Tasks are plain data in and plain data out: line types and conditions travel as dicts, models as their
``.npz`` bytes + JSON manifest, and each worker rebuilds its MuJoCo model — an ``MjModel`` is never sent
across processes. ``spawn`` (not fork) so a worker never inherits a parent's MuJoCo or thread state.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from tqdm import tqdm


def default_workers() -> int:
    """The cores this process may use (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_tasks(
    fn: Callable[..., Any],
    tasks: Sequence[dict[str, Any]],
    *,
    workers: int = 1,
    progress: bool = False,
    desc: str = "tasks",
) -> list[Any]:
    """``[fn(**task) for task in tasks]``, in order, on ``workers`` spawned processes (1: in this process).

    ``fn`` must be a module-level function (it is imported by name in the workers).
    """
    bar = tqdm(total=len(tasks), desc=desc, file=sys.stderr, disable=not progress, leave=False)
    try:
        if workers <= 1 or len(tasks) <= 1:
            in_order: list[Any] = []
            for task in tasks:
                in_order.append(fn(**task))
                bar.update(1)
            return in_order
        results: list[Any] = [None] * len(tasks)
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=context) as pool:
            futures = {pool.submit(fn, **task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update(1)
        return results
    finally:
        bar.close()

"""Fan independent simulation tasks out over processes (spawn), with a tqdm bar on stderr.

Tasks are plain data in and plain data out: line types and conditions travel as dicts, models as their
``.npz`` bytes + JSON manifest, and each worker rebuilds its MuJoCo model — an ``MjModel`` is never sent
across processes. ``spawn`` (not fork) so a worker never inherits a parent's MuJoCo or thread state.

An interrupt (Ctrl-C, SIGINT) or any error in the parent cancels the pending tasks and terminates the
workers at once: the workers ignore SIGINT themselves (a terminal sends it to the whole process group) so
that only the parent decides, and a half-finished fan-out never keeps running behind the user's back.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing import connection
from typing import Any, Protocol

from tqdm import tqdm

from server.workflows.task_log import task_key

#: How often the parent wakes up to notice an interrupt while tasks run, s.
_POLL_S = 0.2
#: Longest an interrupt waits for the workers to be gone, s.
_STOP_S = 6.0


def default_workers() -> int:
    """The cores this process may use (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _ignore_sigint() -> None:
    """Worker initializer: the parent handles Ctrl-C and terminates the workers (module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _TrackedSpawnContext:
    """The ``spawn`` context, remembering every worker process the executor creates through it.

    The executor registers a worker only after starting it, so an interrupt in between would leave a live
    worker that its own bookkeeping does not list; every process made here is listed before it starts.
    """

    def __init__(self) -> None:
        self._base = multiprocessing.get_context("spawn")
        self.processes: list[Any] = []

    def Process(self, *args: Any, **kwargs: Any) -> Any:  # the name of the multiprocessing context API
        process = self._base.Process(*args, **kwargs)
        self.processes.append(process)
        return process

    def __getattr__(self, name: str) -> Any:
        return getattr(self._base, name)


def _stop(pool: ProcessPoolExecutor, futures: dict[Future[Any], int], context: _TrackedSpawnContext) -> None:
    """Cancel what has not started and kill what is running; returns without waiting for the tasks."""
    for future in futures:
        future.cancel()
    # The executor has no public way to stop a running task; terminating its processes is the documented
    # remedy, and shutdown(wait=False) then lets its manager thread notice the broken pool and exit.
    processes = [p for p in context.processes if p.pid is not None]  # started (a pid), even if not registered
    for process in processes:
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + _STOP_S
    for process in processes:
        # A process's sentinel is readable once it has exited. join() cannot be the test: the executor's
        # manager thread reaps the same processes when it sees them die, and a waitpid that loses that
        # race returns "no status" (ECHILD), which join() and is_alive() read as "still running".
        if not connection.wait([process.sentinel], timeout=max(0.0, min(1.0, deadline - time.monotonic()))):
            process.kill()  # still starting up on a loaded machine: SIGKILL cannot be put off
            connection.wait([process.sentinel], timeout=max(0.0, deadline - time.monotonic()))
    # Until each has its exit status (ours or the manager thread's reap), it still counts as alive.
    while any(p.exitcode is None for p in processes) and time.monotonic() < deadline:
        time.sleep(0.005)


class ResultStore(Protocol):
    """Where :func:`run_tasks` keeps each finished result under its task's key, so a rerun resumes
    (:class:`~server.workflows.task_log.TaskLog` for JSON results; a file per result for arrays)."""

    def load(self, keys: Sequence[str]) -> dict[str, Any]:
        """The stored results of those ``keys`` that have one (a key missing or unreadable is left out)."""
        ...

    def save(self, key: str, result: Any) -> None:
        """Keep ``result`` under ``key`` durably before returning."""
        ...


def run_tasks(
    fn: Callable[..., Any],
    tasks: Sequence[dict[str, Any]],
    *,
    workers: int = 1,
    progress: bool = False,
    desc: str = "tasks",
    store: ResultStore | None = None,
    keys: Sequence[str] | None = None,
) -> list[Any]:
    """``[fn(**task) for task in tasks]``, in order, on ``workers`` spawned processes (1: in this process).

    ``fn`` must be a module-level function (it is imported by name in the workers). With a ``store``, a task
    whose key has a stored result is not run again (the stored result is returned) and every other result is
    saved as it arrives, so a rerun after an interrupt resumes. A task's key is ``keys[i]`` or, by default,
    :func:`~server.workflows.task_log.task_key` of ``fn`` and its arguments. Raises what a task raises, or
    KeyboardInterrupt; either way no task keeps running once this returns (module docstring).
    """
    results: list[Any] = [None] * len(tasks)
    todo = list(range(len(tasks)))
    if keys is not None and len(keys) != len(tasks):
        raise ValueError(f"{len(keys)} keys for {len(tasks)} tasks")
    task_keys = list(keys) if keys is not None else [task_key(fn, task) for task in tasks] if store else []
    if store is not None:
        stored = store.load(task_keys)
        todo = [i for i in todo if task_keys[i] not in stored]
        for i in set(range(len(tasks))) - set(todo):
            results[i] = stored[task_keys[i]]
    bar = tqdm(
        total=len(tasks), initial=len(tasks) - len(todo), desc=desc, file=sys.stderr, disable=not progress, leave=False
    )

    def finished(i: int, result: Any) -> None:
        results[i] = result
        if store is not None:
            store.save(task_keys[i], result)
        bar.update(1)

    try:
        if workers <= 1 or len(todo) <= 1:
            for i in todo:
                finished(i, fn(**tasks[i]))
            return results
        context = _TrackedSpawnContext()
        pool = ProcessPoolExecutor(  # type: ignore[call-overload]  # the context is duck-typed (see the class)
            max_workers=min(workers, len(todo)),
            mp_context=context,  # a spawn context that lists its processes
            initializer=_ignore_sigint,
        )
        futures: dict[Future[Any], int] = {}
        try:
            futures = {pool.submit(fn, **tasks[i]): i for i in todo}
            pending = set(futures)
            while pending:
                # A bounded wait: a blocked wait would see a Ctrl-C only when the next task finishes.
                done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
                for future in done:
                    finished(futures[future], future.result())
        except BaseException:
            _stop(pool, futures, context)
            raise
        pool.shutdown(wait=True)
        return results
    finally:
        bar.close()

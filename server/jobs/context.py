"""The handle a running job function gets: progress, cancellation checkpoints and task fan-out."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from server.errors import ServerError
from server.jobs.executors import TaskExecutor, TaskFn, TasksCancelled, run_one
from server.jobs.info import JobInfo
from server.jobs.store import JobStore, check_fraction

#: Least time between two progress writes of one job, s (the API polls; the DB need not see every tick).
PROGRESS_INTERVAL_S = 0.25


class JobCancelled(ServerError):
    """Raised at a checkpoint of a job whose cancellation was requested; the job ends ``cancelled``."""


class LeaseLost(ServerError):
    """This process no longer holds the job (the reconciler of another process took it); stop working."""


class ServerShutdown(ServerError):
    """Raised at a checkpoint when the server shuts down: the job is requeued (idempotent) or failed."""


class JobContext:
    """Passed as the first argument to every job function.

    Attributes:
        job_id: the job's id.
        kind: its registered kind.
        params: its JSON parameters (also passed to the function as keyword arguments).
        attempt: 1 for the first run, 2+ when a lost idempotent job is run again.
        executor: the task executor (Dask or threads) behind :meth:`run_task` and :meth:`map_tasks`.
    """

    def __init__(self, job: JobInfo, *, store: JobStore, owner: str, executor: TaskExecutor) -> None:
        self.job_id = job.id
        self.kind = job.kind
        self.params = dict(job.params)
        self.attempt = job.attempts
        self.executor = executor
        self._store = store
        self._owner = owner
        self._cancel = threading.Event()
        self._lost = threading.Event()
        self._shutdown = threading.Event()
        self._last_write = 0.0
        self.duplicate_results = 0

    # --------------------------------------------------------------- signals from the manager
    def _request_cancel(self) -> None:
        self._cancel.set()

    def _mark_lost(self) -> None:
        self._lost.set()

    def _request_shutdown(self) -> None:
        self._shutdown.set()

    @property
    def cancelled(self) -> bool:
        """True once the job should stop soon: cancel requested, lease lost, or server shutting down."""
        return self._cancel.is_set() or self._lost.is_set() or self._shutdown.is_set()

    def check_cancelled(self) -> None:
        """A checkpoint: raise :class:`LeaseLost`, :class:`ServerShutdown` or :class:`JobCancelled` if the
        job must stop now."""
        if self._lost.is_set():
            raise LeaseLost(f"job {self.job_id} was taken over after its lease expired")
        if self._shutdown.is_set():
            raise ServerShutdown(f"job {self.job_id} was interrupted: the server shut down")
        if self._cancel.is_set():
            raise JobCancelled(f"job {self.job_id} was cancelled")

    # --------------------------------------------------------------- progress
    def progress(self, fraction: float, message: str | None = None, *, force: bool = False) -> None:
        """Report the completed ``fraction`` (0..1) and an optional message; also a cancel checkpoint.

        Writes reach the database at most every :data:`PROGRESS_INTERVAL_S` unless ``force``.
        """
        fraction = check_fraction(fraction)
        self.check_cancelled()
        now = time.monotonic()
        if not force and now - self._last_write < PROGRESS_INTERVAL_S:
            return
        self._last_write = now
        if not self._store.set_progress(self.job_id, self._owner, fraction, message):
            self._mark_lost()
            self.check_cancelled()

    # --------------------------------------------------------------- work on the executor
    @property
    def _key_prefix(self) -> str:
        return f"liveline-{self.job_id}"

    def run_task(self, fn: TaskFn, /, **kwargs: Any) -> Any:
        """Run ``fn(**kwargs)`` on the task executor (a Dask worker process) and return its result.

        Heavy CPU work belongs here rather than in the job thread: the server process keeps its GIL for
        the API. Cancellation interrupts the wait (the worker call itself is abandoned).
        """
        try:
            return run_one(self.executor, fn, kwargs, key_prefix=self._key_prefix, cancelled=lambda: self.cancelled)
        except TasksCancelled:
            self.check_cancelled()
            raise

    def map_tasks(
        self,
        fn: TaskFn,
        tasks: Mapping[str, Mapping[str, Any]],
        *,
        shared: Mapping[str, Any] | None = None,
        progress_span: tuple[float, float] = (0.0, 1.0),
        on_result: Callable[[str, Any], None] | None = None,
    ) -> dict[str, Any]:
        """Fan ``fn(**shared, **tasks[task_id])`` out over the executor; return {task id: result} for all tasks.

        Each result is written to ``job_task_results`` exactly once (deduplicated by task id); tasks with
        a result already written (a resumed job) are not run again. Progress moves linearly through
        ``progress_span`` as tasks finish. Results must be JSON objects.
        """
        results: dict[str, Any] = {}
        written = self._store.task_results(self.job_id)
        for task_id in tasks:
            if task_id in written:
                results[task_id] = written[task_id]
        todo = {task_id: kwargs for task_id, kwargs in tasks.items() if task_id not in results}
        total = max(len(tasks), 1)
        low, high = progress_span
        self.progress(low + (high - low) * len(results) / total, f"{len(results)}/{len(tasks)} tasks done", force=True)
        try:
            for task_id, computed in self.executor.map(
                fn, todo, key_prefix=self._key_prefix, shared=shared, cancelled=lambda: self.cancelled
            ):
                result = computed
                if not self._store.record_task_result(self.job_id, task_id, computed):
                    # Another run wrote this task first: its result is the one that counts.
                    self.duplicate_results += 1
                    result = self._store.task_results(self.job_id)[task_id]
                results[task_id] = result
                if on_result is not None:
                    on_result(task_id, result)
                self.progress(
                    low + (high - low) * len(results) / total,
                    f"{len(results)}/{len(tasks)} tasks done",
                    force=len(results) == len(tasks),
                )
        except TasksCancelled:
            self.check_cancelled()
            raise
        return results

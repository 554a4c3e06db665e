"""Task executors: where the heavy calls of a job run.

A job function itself runs on a thread of the :class:`~server.jobs.manager.JobManager`; what it hands to
``job_context.run_task`` / ``job_context.map_tasks`` runs on a *task executor*:

* :class:`DaskExecutor` — Dask distributed. Without an address it starts, on first use, a LocalCluster
  of worker processes on 127.0.0.1 (2 workers × 1 thread; HTTP endpoints on loopback only) owned by this
  server; with an
  address (``LIVELINE_DASK_SCHEDULER``) it connects to that scheduler, whose workers may be on many
  machines. Task keys are deterministic (``liveline-<job id>-<task id>``), so the scheduler never runs two
  copies of one task for one client, and a task on a lost worker is rescheduled by Dask itself.
* :class:`ThreadExecutor` — a thread pool in this process; no extra processes (tests, tiny installs).

Task functions take plain, serialisable keyword arguments (dicts, bytes, numbers) and rebuild their
objects inside the worker; they must be importable there (module-level functions of installed packages).
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import os
import queue
import sys
import threading
import uuid
from collections.abc import Callable, Iterator, Mapping
from typing import TYPE_CHECKING, Any, Protocol

from server.errors import ServerError

if TYPE_CHECKING:
    from server.settings import Settings

#: ``LIVELINE_DASK_SCHEDULER`` value selecting the in-process :class:`ThreadExecutor`.
THREADS = "threads"
#: Where the LocalCluster's HTTP endpoints (health, metrics; the Bokeh dashboard when installed) listen:
#: loopback on a free port, so several servers on one machine never fight over 8787.
_LOOPBACK_ANY_PORT = "127.0.0.1:0"
#: How often a waiting executor checks for cancellation, s.
POLL_S = 0.2

TaskFn = Callable[..., Any]


class TaskFailed(ServerError):
    """A fan-out task raised (after the executor's retries); ``task_id`` names it."""

    def __init__(self, task_id: str, error: BaseException) -> None:
        self.task_id = task_id
        self.error = error
        super().__init__(f"task {task_id} failed: {type(error).__name__}: {error}", field="task_id")


class TasksCancelled(ServerError):
    """Waiting for tasks stopped because the job was cancelled."""


class TaskExecutor(Protocol):
    """What :class:`~server.jobs.context.JobContext` needs from an executor."""

    name: str

    def map(
        self,
        fn: TaskFn,
        tasks: Mapping[str, Mapping[str, Any]],
        *,
        key_prefix: str,
        shared: Mapping[str, Any] | None = None,
        cancelled: Callable[[], bool] = lambda: False,
    ) -> Iterator[tuple[str, Any]]:
        """Run ``fn(**shared, **tasks[task_id])`` for each task; yield ``(task_id, result)`` as each ends."""

    def close(self) -> None:
        """Release threads, clients and clusters owned by the executor."""


class ThreadExecutor:
    """Runs tasks on a thread pool of ``max_workers`` threads in this process."""

    name = "threads"

    def __init__(self, max_workers: int = 2) -> None:
        self.max_workers = max_workers
        self._pool: cf.ThreadPoolExecutor | None = None
        self._lock = threading.Lock()

    def _get_pool(self) -> cf.ThreadPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = cf.ThreadPoolExecutor(self.max_workers, thread_name_prefix="liveline-task")
            return self._pool

    def map(
        self,
        fn: TaskFn,
        tasks: Mapping[str, Mapping[str, Any]],
        *,
        key_prefix: str,
        shared: Mapping[str, Any] | None = None,
        cancelled: Callable[[], bool] = lambda: False,
    ) -> Iterator[tuple[str, Any]]:
        pool = self._get_pool()
        shared = dict(shared or {})
        pending = {pool.submit(fn, **shared, **kwargs): task_id for task_id, kwargs in tasks.items()}
        try:
            while pending:
                if cancelled():
                    raise TasksCancelled("the job was cancelled while its tasks ran")
                done, _ = cf.wait(pending, timeout=POLL_S, return_when=cf.FIRST_COMPLETED)
                for future in done:
                    task_id = pending.pop(future)
                    error = future.exception()
                    if error is not None:
                        raise TaskFailed(task_id, error)
                    yield task_id, future.result()
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        with self._lock:
            if self._pool is not None:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None


class DaskExecutor:
    """Runs tasks on Dask distributed: the scheduler at ``address``, or a lazily started LocalCluster.

    Args:
        address: scheduler address (``tcp://127.0.0.1:8786``); None or "" starts a LocalCluster.
        n_workers, threads_per_worker: LocalCluster shape (worker processes × threads each).
        retries: extra attempts Dask makes for a task that raised (lost workers are retried regardless).
        memory_limit: per-worker memory limit of the LocalCluster (Dask syntax, e.g. "600MiB"; "auto").
        worker_niceness: CPU niceness of the LocalCluster's processes (Linux; 0 leaves it unchanged).
            Batch work yields the CPU to the API process, whose p99 latency suffers most when the
            workers and the server share two cores.
    """

    name = "dask"

    def __init__(
        self,
        address: str | None = None,
        *,
        n_workers: int = 2,
        threads_per_worker: int = 1,
        retries: int = 1,
        memory_limit: str = "auto",
        worker_niceness: int = 10,
    ) -> None:
        self.address = address or None
        self.n_workers = n_workers
        self.threads_per_worker = threads_per_worker
        self.retries = retries
        self.memory_limit = memory_limit
        self.worker_niceness = worker_niceness
        self._client: Any = None
        self._cluster: Any = None
        self._lock = threading.Lock()

    @property
    def started(self) -> bool:
        """True once the client (and LocalCluster, if any) exists."""
        return self._client is not None

    def client(self) -> Any:
        """The ``distributed.Client``, connecting (or starting the LocalCluster) on first use."""
        with self._lock:
            if self._client is None:
                from distributed import Client

                if self.address is None:
                    self._cluster = _start_local_cluster(
                        niceness=self.worker_niceness,
                        n_workers=self.n_workers,
                        threads_per_worker=self.threads_per_worker,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=_LOOPBACK_ANY_PORT,
                        memory_limit=self.memory_limit,
                        silence_logs=logging.ERROR,
                    )
                    # distributed's Client.__init__ carries no annotations.
                    self._client = Client(self._cluster, set_as_default=False)  # type: ignore[no-untyped-call]
                else:
                    self._client = Client(self.address, set_as_default=False, timeout="30s")  # type: ignore[no-untyped-call]
            return self._client

    def map(
        self,
        fn: TaskFn,
        tasks: Mapping[str, Mapping[str, Any]],
        *,
        key_prefix: str,
        shared: Mapping[str, Any] | None = None,
        cancelled: Callable[[], bool] = lambda: False,
    ) -> Iterator[tuple[str, Any]]:
        client = self.client()
        shared = dict(shared or {})
        finished: queue.Queue[Any] = queue.Queue()
        pending = {}
        for task_id, kwargs in tasks.items():
            future = client.submit(fn, **shared, **kwargs, key=f"{key_prefix}-{task_id}", retries=self.retries)
            pending[future] = task_id
            # Called from a Dask thread when the task ends in any way (result, error, cancel).
            future.add_done_callback(finished.put)
        try:
            while pending:
                if cancelled():
                    raise TasksCancelled("the job was cancelled while its tasks ran")
                try:
                    future = finished.get(timeout=POLL_S)
                except queue.Empty:
                    continue
                done_id = pending.pop(future, None)
                if done_id is None:
                    continue
                if future.status == "error":
                    raise TaskFailed(done_id, future.exception())
                if future.status == "cancelled":
                    raise TaskFailed(done_id, ServerError("the task was cancelled on the cluster"))
                yield done_id, future.result()
                future.release()
        finally:
            if pending:
                client.cancel(list(pending))

    def close(self) -> None:
        with self._lock:
            if self._client is not None:
                self._client.close()
                self._client = None
            if self._cluster is not None:
                self._cluster.close()
                self._cluster = None


def _start_local_cluster(*, niceness: int, **kwargs: Any) -> Any:
    """A ``LocalCluster`` whose processes run at ``niceness``, without changing the caller's priority.

    On Linux niceness belongs to a thread and is inherited by the threads and processes it creates: the
    cluster is built on a helper thread that first lowers its own priority, so the cluster's event loop
    thread and the nanny and worker processes spawned from it all inherit the lower priority.
    """
    from distributed import LocalCluster

    if niceness <= 0 or not sys.platform.startswith("linux"):
        return LocalCluster(**kwargs)  # type: ignore[no-untyped-call]  # distributed's __init__ is unannotated
    box: dict[str, Any] = {}

    def build() -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), niceness)
            box["cluster"] = LocalCluster(**kwargs)  # type: ignore[no-untyped-call]  # unannotated in distributed
        except BaseException as exc:  # re-raised in the caller's thread below
            box["error"] = exc

    helper = threading.Thread(target=build, name="liveline-dask-start")
    helper.start()
    helper.join()
    if "error" in box:
        raise box["error"]
    return box["cluster"]


def run_one(
    executor: TaskExecutor,
    fn: TaskFn,
    kwargs: Mapping[str, Any],
    *,
    key_prefix: str,
    cancelled: Callable[[], bool] = lambda: False,
) -> Any:
    """Run a single call ``fn(**kwargs)`` on ``executor`` and return its result."""
    task_id = uuid.uuid4().hex[:12]
    # Drain the generator (rather than return from inside the loop) so the executor releases the task.
    results = list(executor.map(fn, {task_id: kwargs}, key_prefix=key_prefix, cancelled=cancelled))
    if not results:
        raise ServerError("the executor returned no result")
    return results[0][1]


def executor_from_settings(settings: Settings) -> TaskExecutor:
    """The executor ``settings.dask_scheduler`` selects: "" → lazy LocalCluster, "threads", or an address."""
    address = (settings.dask_scheduler or "").strip()
    if address == THREADS:
        return ThreadExecutor()
    return DaskExecutor(address or None)

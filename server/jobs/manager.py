"""The :class:`JobManager`: what services use to submit, track and cancel durable jobs.

Usage::

    jobs = JobManager(db, executor=executor_from_settings(settings))
    jobs.register("training", train_job)          # train_job(job_context, **params) -> JSON-able dict
    jobs.start()                                  # reconcile after a crash, resume queued jobs
    info = jobs.submit("training", {"seed": 0})
    jobs.get(info.id).progress; jobs.cancel(info.id)
    jobs.shutdown()

Job functions run on a small thread pool in this process; their heavy calls go to the task executor
(``job_context.run_task`` / ``job_context.map_tasks``). A heartbeat thread renews the leases of the jobs this manager
runs, delivers cancel requests made through other processes, and periodically reconciles jobs lost by
other processes sharing the database.
"""

from __future__ import annotations

import builtins
import concurrent.futures as cf
import logging
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from server.db.session import Database
from server.errors import Conflict, Invalid, ServerError
from server.jobs.context import JobCancelled, JobContext, LeaseLost, ServerShutdown
from server.jobs.executors import TaskExecutor, TaskFailed, ThreadExecutor
from server.jobs.info import JobInfo, json_object
from server.jobs.owner import current_owner
from server.jobs.reconciler import ReconcileReport, reconcile
from server.jobs.states import JobState
from server.jobs.store import JobStore

log = logging.getLogger(__name__)

JobFn = Callable[..., Mapping[str, Any] | None]


@dataclass(frozen=True)
class JobKind:
    """A registered job kind: its function and whether re-running it from scratch is safe."""

    name: str
    fn: JobFn
    idempotent: bool
    max_attempts: int


class JobManager:
    """Durable jobs over ``db`` with job functions on ``max_running`` threads and tasks on ``executor``.

    Args:
        db: the database holding the ``jobs`` tables.
        executor: task executor for ``job_context.run_task``/``job_context.map_tasks`` (default: in-process threads).
        max_running: job functions run at once by this manager; more submissions wait queued.
        lease_s: lease length, s; a job whose owner has not heartbeated for this long is lost.
        heartbeat_s: heartbeat period, s (well below ``lease_s``).
        reconcile_every_s: period of the background reconciler pass, s (other processes' lost jobs).
    """

    def __init__(
        self,
        db: Database,
        *,
        executor: TaskExecutor | None = None,
        max_running: int = 2,
        lease_s: float = 30.0,
        heartbeat_s: float = 5.0,
        reconcile_every_s: float = 60.0,
    ) -> None:
        if not heartbeat_s < lease_s:
            raise Invalid(
                f"heartbeat_s={heartbeat_s} must be below lease_s={lease_s}",
                field="heartbeat_s",
                allowed=f"< {lease_s}",
            )
        self.store = JobStore(db)
        self.executor: TaskExecutor = executor if executor is not None else ThreadExecutor()
        self.owner = str(current_owner())
        self.lease_s = lease_s
        self.heartbeat_s = heartbeat_s
        self.reconcile_every_s = reconcile_every_s
        self._kinds: dict[str, JobKind] = {}
        self._pool = cf.ThreadPoolExecutor(max_running, thread_name_prefix="liveline-job")
        self._contexts: dict[str, JobContext] = {}
        self._futures: dict[str, cf.Future[None]] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._heartbeat_thread: threading.Thread | None = None
        self.started = False

    # ----------------------------------------------------------------- set-up
    def register(self, kind: str, fn: JobFn, *, idempotent: bool = False, max_attempts: int = 3) -> None:
        """Register job function ``fn(job_context, **params) -> dict | None`` under ``kind`` (before :meth:`start`)."""
        if kind in self._kinds:
            raise Conflict(f"job kind {kind!r} is already registered", field="kind")
        self._kinds[kind] = JobKind(kind, fn, idempotent, max_attempts)

    @property
    def kinds(self) -> list[str]:
        return sorted(self._kinds)

    def start(self) -> ReconcileReport:
        """Reconcile lost jobs, run every queued job, start heartbeats; returns the reconciler's report.

        Queued jobs of kinds this manager does not know are failed with the reason: nothing could run them.
        """
        if self.started:
            raise Conflict("the job manager is already started", field="state")
        self.started = True
        report = reconcile(self.store)
        if report.total:
            log.warning(
                "reconciled lost jobs: failed %s, requeued %s, cancelled %s",
                report.failed,
                report.requeued,
                report.cancelled,
            )
        for job in self.store.queued():
            if job.kind in self._kinds:
                self._dispatch(job.id)
            else:
                self.store.fail_queued(
                    job.id,
                    f"job kind {job.kind!r} is not registered in this server "
                    f"(registered: {', '.join(self.kinds) or 'none'})",
                )
        self._heartbeat_thread = threading.Thread(target=self._heartbeat_loop, name="liveline-heartbeat", daemon=True)
        self._heartbeat_thread.start()
        return report

    def shutdown(self, *, wait_s: float = 10.0) -> None:
        """Interrupt running jobs, wait up to ``wait_s`` for them, stop heartbeats, close the executor.

        An interrupted job goes back to ``queued`` if it is idempotent (the next start resumes it), else
        it fails with "the server shut down". Jobs that do not reach a checkpoint in time keep their lease;
        the next start reconciles them as lost.
        """
        self._stop.set()
        with self._lock:
            contexts = list(self._contexts.values())
            futures = list(self._futures.values())
        for job_context in contexts:
            job_context._request_shutdown()
        cf.wait(futures, timeout=wait_s)
        self._pool.shutdown(wait=False, cancel_futures=True)
        if self._heartbeat_thread is not None:
            self._heartbeat_thread.join(timeout=self.heartbeat_s + 1)
        self.executor.close()

    # ----------------------------------------------------------------- the service-facing API
    def submit(
        self, kind: str, params: Mapping[str, Any] | None = None, *, check: Callable[[Any], None] | None = None
    ) -> JobInfo:
        """Queue a job of a registered ``kind`` with JSON ``params``; it starts when a runner is free.

        ``check(session)``: see :meth:`JobStore.create` (runs in the job's insert transaction, may raise).
        """
        spec = self._kinds.get(kind)
        if spec is None:
            raise Invalid(f"unknown job kind {kind!r}", field="kind", allowed=", ".join(self.kinds) or "none")
        if self._stop.is_set():
            raise Conflict("the job manager is shut down", field="state")
        info = self.store.create(kind, params, idempotent=spec.idempotent, max_attempts=spec.max_attempts, check=check)
        if self.started:
            self._dispatch(info.id)
        return info

    def get(self, job_id: str) -> JobInfo:
        """The job ``job_id`` (raises :class:`server.errors.NotFound`)."""
        return self.store.get(job_id)

    def list(
        self, *, kind: str | None = None, state: str | JobState | None = None, limit: int = 50, offset: int = 0
    ) -> list[JobInfo]:
        """Jobs, newest first."""
        return self.store.list(kind=kind, state=state, limit=limit, offset=offset)

    def count(self, *, kind: str | None = None, state: str | JobState | None = None) -> int:
        return self.store.count(kind=kind, state=state)

    def cancel(self, job_id: str) -> JobInfo:
        """Cancel a queued job at once or ask a running one to stop (see :meth:`JobStore.request_cancel`)."""
        info = self.store.request_cancel(job_id)
        with self._lock:
            job_context = self._contexts.get(job_id)
        if job_context is not None:
            job_context._request_cancel()
        return info

    def wait(self, job_id: str, timeout_s: float | None = None, *, poll_s: float = 0.05) -> JobInfo:
        """Block until ``job_id`` is terminal (or ``timeout_s`` passes) and return its latest snapshot."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            info = self.store.get(job_id)
            if info.terminal or (deadline is not None and time.monotonic() >= deadline):
                return info
            time.sleep(poll_s)

    def task_results(self, job_id: str) -> dict[str, dict[str, Any]]:
        """{task id: result} written by the job's fan-out tasks."""
        self.store.get(job_id)
        return self.store.task_results(job_id)

    def reconcile(self) -> ReconcileReport:
        """One reconciler pass now (leaving this manager's own jobs alone); requeued jobs are run here."""
        report = reconcile(self.store, exclude_owner=self.owner)
        for job_id in report.requeued:
            self._dispatch(job_id)
        return report

    # ----------------------------------------------------------------- running jobs
    def _dispatch(self, job_id: str) -> None:
        with self._lock:
            if job_id in self._futures:
                return
            try:
                self._futures[job_id] = self._pool.submit(self._run, job_id)
            except RuntimeError:  # pool already shut down: the job stays queued for the next start
                return

    def _run(self, job_id: str) -> None:
        try:
            if self._stop.is_set() or not self.store.claim(job_id, self.owner, lease_s=self.lease_s):
                return  # cancelled meanwhile, or claimed by another process
            job = self.store.get(job_id)
            job_context = JobContext(job, store=self.store, owner=self.owner, executor=self.executor)
            with self._lock:
                self._contexts[job_id] = job_context
            if job.cancel_requested:
                job_context._request_cancel()
            self._execute(job, job_context)
        except Exception:  # a bug in the machinery itself; the lease will expire and the reconciler acts
            log.exception("job runner failed for %s", job_id)
        finally:
            with self._lock:
                self._contexts.pop(job_id, None)
                self._futures.pop(job_id, None)

    def _execute(self, job: JobInfo, job_context: JobContext) -> None:
        spec = self._kinds[job.kind]
        try:
            job_context.check_cancelled()
            result = spec.fn(job_context, **job.params)
        except LeaseLost:
            log.warning("job %s: lease lost; another process reconciled it", job.id)
            return
        except ServerShutdown:
            if spec.idempotent:
                self.store.requeue_lost(job.id, self.owner, "the server shut down while the job ran")
            else:
                self.store.finish(
                    job.id,
                    self.owner,
                    JobState.FAILED,
                    message="failed",
                    error="interrupted: the server shut down while the job ran",
                )
            return
        except JobCancelled:
            self.store.finish(job.id, self.owner, JobState.CANCELLED, message="cancelled")
            return
        except TaskFailed as exc:
            self.store.finish(job.id, self.owner, JobState.FAILED, error=str(exc), message="failed")
            return
        except Exception as exc:
            error = f"{type(exc).__name__}: {exc}"
            if not isinstance(exc, ServerError):
                log.exception("job %s (%s) raised", job.id, job.kind)
            self.store.finish(job.id, self.owner, JobState.FAILED, error=error, message="failed")
            return
        try:
            payload = json_object(result, field="result")
        except Invalid as exc:
            self.store.finish(job.id, self.owner, JobState.FAILED, error=f"invalid job result: {exc}")
            return
        self.store.finish(job.id, self.owner, JobState.SUCCEEDED, result=payload, message="done")

    def _heartbeat_loop(self) -> None:
        last_reconcile = time.monotonic()
        while not self._stop.wait(self.heartbeat_s):
            try:
                self._heartbeat_once()
                if time.monotonic() - last_reconcile >= self.reconcile_every_s:
                    last_reconcile = time.monotonic()
                    self.reconcile()
            except Exception:  # keep heartbeating through transient DB errors (locked, reconnect)
                log.exception("job heartbeat failed")

    def _heartbeat_once(self) -> None:
        with self._lock:
            contexts = dict(self._contexts)
        held = self.store.heartbeat(list(contexts), self.owner, lease_s=self.lease_s)
        for job_id, job_context in contexts.items():
            if job_id not in held:
                if not self.store.get(job_id).terminal:
                    job_context._mark_lost()
            elif held[job_id]:
                job_context._request_cancel()

    def running_ids(self) -> builtins.list[str]:
        """Ids of the jobs this manager is running now."""
        with self._lock:
            return list(self._contexts)

"""Durable job storage: guarded state transitions, leases, progress and exactly-once task results.

Every state change is one compare-and-set ``UPDATE jobs SET ... WHERE id = :id AND state = :expected
[AND lease_owner = :owner]``; the row count says whether this caller won. That keeps the state machine
of :mod:`server.jobs.states` true under concurrent writers (two server processes on one PostgreSQL
database, a heartbeat thread and an API cancel) without holding row locks across Python code.

Times are UTC; every method that depends on the clock takes an optional ``now`` so tests can move time.
"""

from __future__ import annotations

import builtins
import math
from collections.abc import Callable, Mapping
from datetime import datetime, timedelta
from typing import Any, cast

from sqlalchemy import func, insert, select, update
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.engine import CursorResult
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.db.base import utcnow
from server.db.models.job import KIND_LENGTH, TASK_ID_LENGTH, Job, JobTaskResult
from server.db.session import Database
from server.errors import Conflict, Invalid, NotFound
from server.jobs.info import JobInfo, json_object
from server.jobs.states import JobState, parse_state

#: Largest page of :meth:`JobStore.list`.
MAX_PAGE = 500


class JobStore:
    """Job rows in ``db`` (a :class:`server.db.session.Database`)."""

    def __init__(self, db: Database) -> None:
        self.db = db

    # ----------------------------------------------------------------- create and read
    def create(
        self,
        kind: str,
        params: Mapping[str, Any] | None = None,
        *,
        idempotent: bool = False,
        max_attempts: int = 3,
        check: Callable[[Session], None] | None = None,
    ) -> JobInfo:
        """Insert a queued job. ``params`` must be a JSON object; ``max_attempts`` >= 1.

        ``check(session)`` runs in the same write transaction just before the insert (and may raise to refuse
        the job): what it checks (that the job's inputs exist) then cannot change before the job is visible
        to :func:`server.services.deletion.refuse_if_in_use`, which runs in a delete's write transaction.
        """
        if not isinstance(kind, str) or not 0 < len(kind) <= KIND_LENGTH:
            raise Invalid("job kind must be a non-empty string", field="kind", allowed=f"1..{KIND_LENGTH} characters")
        if not isinstance(max_attempts, int) or max_attempts < 1:
            raise Invalid(f"must be an integer >= 1, got {max_attempts!r}", field="max_attempts")
        row = Job(
            kind=kind,
            state=JobState.QUEUED.value,
            params=json_object(params, field="params"),
            idempotent=bool(idempotent),
            max_attempts=max_attempts,
            progress=0.0,
            message="queued",
            attempts=0,
            cancel_requested=False,
            created_at=utcnow(),
        )
        with self.db.write() as session:
            if check is not None:
                check(session)
            session.add(row)
            session.flush()
            return JobInfo.from_row(row)

    def get(self, job_id: str) -> JobInfo:
        """The job ``job_id``; raises :class:`server.errors.NotFound` naming ``job_id``."""
        with self.db.read() as session:
            row = session.get(Job, job_id)
            if row is None:
                raise NotFound(f"no job {job_id!r}", field="job_id")
            return JobInfo.from_row(row)

    def list(
        self,
        *,
        kind: str | None = None,
        state: str | JobState | None = None,
        limit: int = 50,
        offset: int = 0,
    ) -> list[JobInfo]:
        """Jobs, newest first, filtered by ``kind`` and ``state``; ``limit`` 1..500, ``offset`` >= 0."""
        if not isinstance(limit, int) or not 1 <= limit <= MAX_PAGE:
            raise Invalid(f"got {limit!r}", field="limit", allowed=f"1..{MAX_PAGE}")
        if not isinstance(offset, int) or offset < 0:
            raise Invalid(f"got {offset!r}", field="offset", allowed=">= 0")
        query = self._filtered(select(Job), kind, state)
        query = query.order_by(Job.created_at.desc(), Job.id.desc()).limit(limit).offset(offset)
        with self.db.read() as session:
            return [JobInfo.from_row(row) for row in session.scalars(query)]

    def count(self, *, kind: str | None = None, state: str | JobState | None = None) -> int:
        """Number of jobs matching ``kind`` and ``state``."""
        query = self._filtered(select(func.count()).select_from(Job), kind, state)
        with self.db.read() as session:
            return int(session.scalar(query) or 0)

    @staticmethod
    def _filtered(query: Any, kind: str | None, state: str | JobState | None) -> Any:
        if kind is not None:
            query = query.where(Job.kind == kind)
        if state is not None:
            query = query.where(Job.state == parse_state(state).value)
        return query

    def queued(self) -> builtins.list[JobInfo]:
        """Every queued job, oldest first (what a starting manager must run)."""
        query = select(Job).where(Job.state == JobState.QUEUED.value).order_by(Job.created_at, Job.id)
        with self.db.read() as session:
            return [JobInfo.from_row(row) for row in session.scalars(query)]

    def running(self) -> builtins.list[JobInfo]:
        """Every running job (what the reconciler inspects)."""
        query = select(Job).where(Job.state == JobState.RUNNING.value).order_by(Job.created_at)
        with self.db.read() as session:
            return [JobInfo.from_row(row) for row in session.scalars(query)]

    # ----------------------------------------------------------------- guarded transitions
    def _cas(self, job_id: str, expected: JobState, values: dict[str, Any], *, owner: str | None = None) -> bool:
        """Apply ``values`` if the job is in ``expected`` (and held by ``owner`` when given)."""
        query = update(Job).where(Job.id == job_id, Job.state == expected.value)
        if owner is not None:
            query = query.where(Job.lease_owner == owner)
        with self.db.write() as session:
            # An UPDATE answers with a cursor result, which carries the matched row count.
            result = cast(
                CursorResult[Any],
                session.execute(query.values(**values).execution_options(synchronize_session=False)),
            )
            return result.rowcount == 1

    def claim(self, job_id: str, owner: str, *, lease_s: float, now: datetime | None = None) -> bool:
        """queued → running under ``owner``'s lease for ``lease_s`` s; False if someone else won."""
        now = now or utcnow()
        return self._cas(
            job_id,
            JobState.QUEUED,
            {
                "state": JobState.RUNNING.value,
                "lease_owner": owner,
                "lease_expires_at": now + timedelta(seconds=lease_s),
                "heartbeat_at": now,
                "started_at": now,
                "attempts": Job.attempts + 1,
                "message": "running",
                "error": None,
            },
        )

    def heartbeat(
        self, job_ids: builtins.list[str], owner: str, *, lease_s: float, now: datetime | None = None
    ) -> dict[str, bool]:
        """Renew ``owner``'s leases on ``job_ids``; returns {job id: cancel requested} of the leases still held.

        A job missing from the answer was taken away (reconciled as lost, or finished elsewhere); its
        runner must stop.
        """
        if not job_ids:
            return {}
        now = now or utcnow()
        held = (Job.id.in_(job_ids), Job.state == JobState.RUNNING.value, Job.lease_owner == owner)
        with self.db.write() as session:
            session.execute(
                update(Job)
                .where(*held)
                .values(heartbeat_at=now, lease_expires_at=now + timedelta(seconds=lease_s))
                .execution_options(synchronize_session=False)
            )
            rows = session.execute(select(Job.id, Job.cancel_requested).where(*held)).all()
        return {job_id: bool(flag) for job_id, flag in rows}

    def set_progress(self, job_id: str, owner: str, fraction: float, message: str | None = None) -> bool:
        """Store progress ``fraction`` (0..1) and ``message`` of a running job; False if the lease is lost."""
        fraction = check_fraction(fraction)
        values: dict[str, Any] = {"progress": fraction}
        if message is not None:
            values["message"] = str(message)
        return self._cas(job_id, JobState.RUNNING, values, owner=owner)

    def finish(
        self,
        job_id: str,
        owner: str,
        state: JobState,
        *,
        result: Mapping[str, Any] | None = None,
        error: str | None = None,
        message: str | None = None,
        now: datetime | None = None,
    ) -> bool:
        """running → ``state`` (succeeded, failed or cancelled) for the lease holder; False if it lost the lease."""
        if not state.terminal:
            raise Invalid(f"{state.value} is not an end state", field="state", allowed="succeeded, failed, cancelled")
        values: dict[str, Any] = {
            "state": state.value,
            "finished_at": now or utcnow(),
            "lease_owner": None,
            "lease_expires_at": None,
            "message": message if message is not None else state.value,
        }
        if state is JobState.SUCCEEDED:
            values["progress"] = 1.0
            values["result"] = json_object(result, field="result")
        if error is not None:
            values["error"] = error
        return self._cas(job_id, JobState.RUNNING, values, owner=owner)

    def fail_queued(self, job_id: str, error: str, *, now: datetime | None = None) -> bool:
        """queued → failed with ``error`` (the job can never run, e.g. its kind is unknown)."""
        return self._cas(
            job_id,
            JobState.QUEUED,
            {
                "state": JobState.FAILED.value,
                "error": error,
                "message": "failed",
                "finished_at": now or utcnow(),
            },
        )

    def request_cancel(self, job_id: str, *, now: datetime | None = None) -> JobInfo:
        """Cancel ``job_id``: a queued job ends cancelled at once, a running one gets ``cancel_requested``.

        Cancelling a cancelled job returns it unchanged; a succeeded or failed job raises
        :class:`server.errors.Conflict`.
        """
        now = now or utcnow()
        if self._cas(
            job_id,
            JobState.QUEUED,
            {
                "state": JobState.CANCELLED.value,
                "finished_at": now,
                "message": "cancelled before it started",
                "cancel_requested": True,
            },
        ):
            return self.get(job_id)
        if self._cas(job_id, JobState.RUNNING, {"cancel_requested": True, "message": "cancel requested"}):
            return self.get(job_id)
        info = self.get(job_id)
        if info.state in (JobState.SUCCEEDED, JobState.FAILED):
            raise Conflict(
                f"job {job_id} already {info.state.value}; only queued or running jobs can be cancelled",
                field="state",
                allowed="queued, running",
            )
        if info.state is JobState.CANCELLED:
            return info
        # The state moved between the two updates (claimed just now): try the running branch again.
        return self.request_cancel(job_id, now=now)

    def requeue_lost(self, job_id: str, owner: str | None, reason: str) -> bool:
        """running → queued for a lost idempotent job still recorded under ``owner``."""
        return self._cas(
            job_id,
            JobState.RUNNING,
            {
                "state": JobState.QUEUED.value,
                "lease_owner": None,
                "lease_expires_at": None,
                "message": f"requeued: {reason}",
                "progress": 0.0,
            },
            owner=owner,
        )

    def end_lost(
        self, job_id: str, owner: str | None, state: JobState, reason: str, *, now: datetime | None = None
    ) -> bool:
        """running → failed (or cancelled, when a cancel was pending) for a lost job under ``owner``."""
        values: dict[str, Any] = {
            "state": state.value,
            "lease_owner": None,
            "lease_expires_at": None,
            "finished_at": now or utcnow(),
            "message": state.value,
        }
        if state is JobState.FAILED:
            values["error"] = reason
        return self._cas(job_id, JobState.RUNNING, values, owner=owner)

    # ----------------------------------------------------------------- task results (exactly once)
    def record_task_result(self, job_id: str, task_id: str, result: Mapping[str, Any]) -> bool:
        """Insert the result of task ``task_id`` of ``job_id`` unless one exists; True if this call wrote it."""
        if not isinstance(task_id, str) or not 0 < len(task_id) <= TASK_ID_LENGTH:
            raise Invalid(
                "task id must be a non-empty string", field="task_id", allowed=f"1..{TASK_ID_LENGTH} characters"
            )
        values = {
            "job_id": job_id,
            "task_id": task_id,
            "result": json_object(result, field="result"),
            "created_at": utcnow(),
        }
        dialect = self.db.engine.dialect.name
        with self.db.write() as session:
            if dialect in ("sqlite", "postgresql"):
                module = sqlite if dialect == "sqlite" else postgresql
                query = (
                    module.insert(JobTaskResult)
                    .values(**values)
                    .on_conflict_do_nothing(index_elements=["job_id", "task_id"])
                    .returning(JobTaskResult.id)
                )
                return session.execute(query).scalar() is not None
            try:
                with session.begin_nested():
                    session.execute(insert(JobTaskResult).values(**values))
            except IntegrityError:
                return False
            return True

    def task_results(self, job_id: str) -> dict[str, dict[str, Any]]:
        """{task id: result} of every task result written for ``job_id``."""
        query = select(JobTaskResult.task_id, JobTaskResult.result).where(JobTaskResult.job_id == job_id)
        with self.db.read() as session:
            return {task_id: result for task_id, result in session.execute(query)}


def check_fraction(fraction: float) -> float:
    """``fraction`` as a float in 0..1; raises :class:`server.errors.Invalid` naming ``progress``."""
    try:
        value = float(fraction)
    except (TypeError, ValueError):
        raise Invalid(f"must be a number, got {fraction!r}", field="progress", allowed="0..1") from None
    if not math.isfinite(value) or not 0.0 <= value <= 1.0:
        raise Invalid(f"got {fraction!r}", field="progress", allowed="0..1")
    return value

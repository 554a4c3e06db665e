"""Durable job rows and the exactly-once task-result table.

A :class:`Job` is one unit of user-visible work (a training run, a generation, a sweep). Its ``state``
follows the machine in :mod:`server.jobs.states`; every change of state is a guarded ``UPDATE ... WHERE
state = <expected>`` issued by :mod:`server.jobs.store`, never an ORM attribute write, so two processes
can never both move the same job.

The lease (``lease_owner``, ``lease_expires_at``) says which server process runs the job and until when
that claim is valid without a fresh heartbeat; the start-up reconciler fails (or requeues) running jobs
whose lease has expired or whose owner process is gone.

A :class:`JobTaskResult` holds the result of one fan-out task of a job (one insertion run of a sweep).
``(job_id, task_id)`` is unique and rows are inserted with "on conflict do nothing", so a task that Dask
ran twice (a worker was lost after it finished the task but before the scheduler heard of it) is still
written once.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    CheckConstraint,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import ID_LENGTH, Base, UTCDateTime, created_at_column, id_column

#: Longest accepted job kind name ("training", "sweep", ...).
KIND_LENGTH = 64
#: Longest lease-owner identity ("host:pid:start-time:token").
OWNER_LENGTH = 200
#: Longest task id of a fan-out task (deterministic, built from the task's parameters).
TASK_ID_LENGTH = 255


class Job(Base):
    """One durable job.

    Attributes:
        id: ``job_<16 hex>``.
        kind: registered job kind, e.g. ``"training"`` or ``"sweep"``.
        state: ``queued`` | ``running`` | ``succeeded`` | ``failed`` | ``cancelled``.
        params: JSON parameters the job function is called with.
        progress: completed fraction, 0..1.
        message: last human-readable progress message.
        result: JSON result of a succeeded job.
        error: why the job failed (exception text, or the reconciler's lease-expiry reason).
        lease_owner: identity of the server process that runs the job (None unless running).
        lease_expires_at: UTC time after which the claim is void without a new heartbeat.
        heartbeat_at: UTC time of the owner's last heartbeat.
        idempotent: True if re-running the job from scratch is safe; the reconciler requeues those.
        attempts: how many times the job has been started (claimed).
        max_attempts: starts allowed before a lost idempotent job is failed instead of requeued.
        cancel_requested: set by a cancel of a running job; the job stops at its next checkpoint.
        created_at, started_at, finished_at: UTC timestamps (started = last claim).
    """

    __tablename__ = "jobs"
    __table_args__ = (
        CheckConstraint("state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')", name="state_valid"),
        CheckConstraint("progress >= 0 AND progress <= 1", name="progress_range"),
        Index("ix_jobs_state_kind", "state", "kind"),
        Index("ix_jobs_created_at", "created_at"),
    )

    id: Mapped[str] = id_column("job")
    kind: Mapped[str] = mapped_column(String(KIND_LENGTH), nullable=False)
    state: Mapped[str] = mapped_column(String(16), nullable=False, default="queued")
    params: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False, default=dict)
    progress: Mapped[float] = mapped_column(Float, nullable=False, default=0.0)
    message: Mapped[str] = mapped_column(Text, nullable=False, default="")
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    lease_owner: Mapped[str | None] = mapped_column(String(OWNER_LENGTH), nullable=True)
    lease_expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    heartbeat_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    idempotent: Mapped[bool] = mapped_column(Boolean, nullable=False, default=False)
    attempts: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, nullable=False, default=3)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, nullable=False, default=False)
    created_at: Mapped[datetime] = created_at_column()
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)


class JobTaskResult(Base):
    """The result of one fan-out task of a job, written exactly once.

    Attributes:
        id: surrogate key (autoincrement).
        job_id: the owning job; rows go with it.
        task_id: deterministic id of the task within the job (built from its parameters).
        result: the task's JSON result.
        created_at: UTC time the first (and only) copy was written.
    """

    __tablename__ = "job_task_results"
    __table_args__ = (UniqueConstraint("job_id", "task_id", name="uq_job_task_results_job_task"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    job_id: Mapped[str] = mapped_column(String(ID_LENGTH), ForeignKey("jobs.id", ondelete="CASCADE"), nullable=False)
    task_id: Mapped[str] = mapped_column(String(TASK_ID_LENGTH), nullable=False)
    result: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    created_at: Mapped[datetime] = created_at_column()

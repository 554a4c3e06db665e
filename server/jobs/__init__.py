"""Durable jobs and scale-out executors.

Services build one :class:`JobManager`, register their job kinds, and :meth:`JobManager.start` it once at
start-up (that runs the crash reconciler). Job functions get a :class:`JobContext` for progress,
cancellation checkpoints and fan-out over the task executor (Dask or threads).
"""

from server.jobs.context import JobCancelled, JobContext, LeaseLost, ServerShutdown
from server.jobs.executors import (
    DaskExecutor,
    TaskExecutor,
    TaskFailed,
    ThreadExecutor,
    executor_from_settings,
)
from server.jobs.info import JobInfo
from server.jobs.manager import JobManager
from server.jobs.reconciler import ReconcileReport, reconcile
from server.jobs.states import JobState

__all__ = [
    "DaskExecutor",
    "JobCancelled",
    "JobContext",
    "JobInfo",
    "JobManager",
    "JobState",
    "LeaseLost",
    "ReconcileReport",
    "ServerShutdown",
    "TaskExecutor",
    "TaskFailed",
    "ThreadExecutor",
    "executor_from_settings",
    "reconcile",
]

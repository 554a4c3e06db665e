"""The reconciler: after a crash no job stays "running" and none is silently lost.

A running job is *lost* when its lease has expired (its owner stopped heartbeating) or, checked at once,
when its owner is a process on this host that no longer exists (``kill -9`` followed by an immediate
restart, before the lease runs out). A lost job

* with a pending cancel request ends ``cancelled``;
* that is idempotent and has attempts left goes back to ``queued`` (the manager runs it again; sweeps
  resume, skipping the tasks whose results are already written);
* otherwise ends ``failed`` with the reason in ``error``.

Every decision is a compare-and-set on the observed owner, so a job whose owner heartbeats in the
meantime is left alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

from server.db.base import utcnow
from server.jobs.info import JobInfo
from server.jobs.owner import owner_is_dead, parse_owner
from server.jobs.states import JobState
from server.jobs.store import JobStore


@dataclass(frozen=True)
class ReconcileReport:
    """What one reconciler pass did (job ids)."""

    failed: list[str] = field(default_factory=list)
    requeued: list[str] = field(default_factory=list)
    cancelled: list[str] = field(default_factory=list)

    @property
    def total(self) -> int:
        return len(self.failed) + len(self.requeued) + len(self.cancelled)


def loss_reason(job: JobInfo, now: datetime) -> str | None:
    """Why ``job`` (running) counts as lost at ``now``, or None if its owner still holds it."""
    owner = job.lease_owner
    heartbeat = job.heartbeat_at.isoformat() if job.heartbeat_at else "never"
    if owner_is_dead(owner):
        parsed = parse_owner(owner) if owner else None
        who = f"process {parsed.pid} on {parsed.host}" if parsed else "no owner"
        return (
            f"the server process running this job is gone ({who}; last heartbeat {heartbeat}): it crashed or was killed"
        )
    if job.lease_expires_at is None or job.lease_expires_at <= now:
        expiry = job.lease_expires_at.isoformat() if job.lease_expires_at else "unset"
        return (
            f"lease expired at {expiry} (owner {owner}; last heartbeat {heartbeat}): the server "
            "process running this job stopped heartbeating"
        )
    return None


def reconcile(store: JobStore, *, now: datetime | None = None, exclude_owner: str | None = None) -> ReconcileReport:
    """One pass over the running jobs of ``store``; jobs held by ``exclude_owner`` (the caller) are skipped."""
    now = now or utcnow()
    report = ReconcileReport()
    for job in store.running():
        if exclude_owner is not None and job.lease_owner == exclude_owner:
            continue
        reason = loss_reason(job, now)
        if reason is None:
            continue
        if job.cancel_requested:
            if store.end_lost(job.id, job.lease_owner, JobState.CANCELLED, reason, now=now):
                report.cancelled.append(job.id)
        elif job.idempotent and job.attempts < job.max_attempts:
            if store.requeue_lost(
                job.id, job.lease_owner, f"{reason}; attempt {job.attempts + 1} of {job.max_attempts} follows"
            ):
                report.requeued.append(job.id)
        else:
            if job.idempotent:
                reason += f"; gave up after {job.attempts} attempts"
            if store.end_lost(job.id, job.lease_owner, JobState.FAILED, reason, now=now):
                report.failed.append(job.id)
    return report

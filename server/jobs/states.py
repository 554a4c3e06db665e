"""The job state machine: queued → running → succeeded | failed | cancelled.

Allowed transitions::

    queued  → running     a server process claims the job (takes the lease)
    queued  → cancelled   cancelled before it started
    queued  → failed      nothing can run it (unknown kind at start-up)
    running → succeeded   the job function returned
    running → failed      the job function raised, or its lease expired (reconciler)
    running → cancelled   the job stopped at a checkpoint after a cancel request
    running → queued      the reconciler requeues an idempotent job whose lease expired

The three end states are terminal: nothing leaves them. :mod:`server.jobs.store` enforces the machine in
the database with compare-and-set updates; :func:`check_transition` is the same rule for callers that
want to validate a request before touching the database.
"""

from __future__ import annotations

from enum import StrEnum

from server.errors import Conflict, Invalid


class JobState(StrEnum):
    """State of a durable job (the string value is what the database and the API hold)."""

    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"

    @property
    def terminal(self) -> bool:
        """True for succeeded, failed and cancelled."""
        return self in TERMINAL_STATES


TERMINAL_STATES = frozenset({JobState.SUCCEEDED, JobState.FAILED, JobState.CANCELLED})

#: For each state, the states it may move to.
TRANSITIONS: dict[JobState, frozenset[JobState]] = {
    JobState.QUEUED: frozenset({JobState.RUNNING, JobState.CANCELLED, JobState.FAILED}),
    JobState.RUNNING: frozenset({JobState.SUCCEEDED, JobState.FAILED, JobState.CANCELLED, JobState.QUEUED}),
    JobState.SUCCEEDED: frozenset(),
    JobState.FAILED: frozenset(),
    JobState.CANCELLED: frozenset(),
}

STATE_NAMES = ", ".join(state.value for state in JobState)


def parse_state(value: str | JobState) -> JobState:
    """The :class:`JobState` named by ``value``; raises :class:`server.errors.Invalid` naming ``state``."""
    try:
        return JobState(value)
    except ValueError:
        raise Invalid(f"unknown job state {value!r}", field="state", allowed=STATE_NAMES) from None


def can_transition(source: JobState, target: JobState) -> bool:
    """True if the machine allows ``source → target``."""
    return target in TRANSITIONS[source]


def check_transition(source: JobState, target: JobState) -> None:
    """Raise :class:`server.errors.Conflict` unless ``source → target`` is allowed."""
    if not can_transition(source, target):
        allowed = ", ".join(sorted(s.value for s in TRANSITIONS[source])) or "none (terminal state)"
        raise Conflict(f"a {source.value} job cannot become {target.value}", field="state", allowed=allowed)

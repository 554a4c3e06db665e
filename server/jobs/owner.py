"""Lease-owner identities: which server process holds a job, and whether that process still lives.

An owner id is ``"<host>:<pid>:<process start time, ms>:<token>"``. The start time guards against pid
reuse: a process with the same pid but a different start time is a different process. On start-up the
reconciler treats a running job whose owner is on this host but no longer alive as lost at once, without
waiting for its lease to time out (after ``kill -9`` and an immediate restart, the lease has not expired
yet, but its owner is provably gone).
"""

from __future__ import annotations

import os
import socket
import uuid
from dataclasses import dataclass

import psutil


@dataclass(frozen=True)
class OwnerId:
    """A parsed owner id.

    Attributes:
        host: host name of the owning process.
        pid: its process id.
        start_ms: its start time, ms since the epoch (psutil ``create_time``).
        token: a random token distinguishing managers within one process.
    """

    host: str
    pid: int
    start_ms: int
    token: str

    def __str__(self) -> str:
        return f"{self.host}:{self.pid}:{self.start_ms}:{self.token}"


def _start_ms(pid: int) -> int:
    return int(round(psutil.Process(pid).create_time() * 1000))


def current_owner() -> OwnerId:
    """A new owner id for a job manager in this process."""
    pid = os.getpid()
    return OwnerId(socket.gethostname(), pid, _start_ms(pid), uuid.uuid4().hex[:8])


def parse_owner(text: str) -> OwnerId | None:
    """The :class:`OwnerId` in ``text``, or None if it is not in the owner-id format."""
    parts = text.rsplit(":", 3)
    if len(parts) != 4:
        return None
    host, pid, start_ms, token = parts
    try:
        return OwnerId(host, int(pid), int(start_ms), token)
    except ValueError:
        return None


def owner_is_dead(text: str | None) -> bool:
    """True only when the owner is provably gone: on this host, and no process with its pid and start time.

    Owners on other hosts (or unparsable ids) are never declared dead here; their leases expire instead.
    """
    if text is None:
        return True
    owner = parse_owner(text)
    if owner is None or owner.host != socket.gethostname():
        return False
    try:
        # Start times are rounded to ms on both sides; allow one tick of jitter from float conversion.
        return abs(_start_ms(owner.pid) - owner.start_ms) > 1
    except (psutil.NoSuchProcess, psutil.ZombieProcess):
        return True
    except psutil.AccessDenied:
        return False

"""Keeps the studio's lists current: one thread asks Services for the newest row of each list every few seconds.

A dataset built through the API, a run finished elsewhere or a model trained by a job then appears in the
dropdowns without a Refresh click. Each poll costs one ``list(limit=1)`` per kind (newest id and total), so
watching is cheap; listeners run only when a signature changed, on the watcher's thread.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from web.services_port import StudioServices

_log = logging.getLogger(__name__)

#: Seconds between two polls.
POLL_S = 2.0

Signature = tuple[tuple[int, str | None], ...]


def list_signature(services: StudioServices) -> Signature:
    """(total, newest id) of models, datasets, runs and recordings: changes whenever a row is added."""
    pages = (
        services.models.list(limit=1),
        services.datasets.list(limit=1),
        services.runs.list(limit=1),
        services.recordings.list(limit=1, status="complete"),
    )
    return tuple((int(page.total), page.items[0].id if page.items else None) for page in pages)


class ListWatcher:
    """Calls every listener after the lists changed; :meth:`stop` ends the thread.

    Args:
        services: the service layer to poll.
        poll_s: seconds between polls (> 0).
    """

    def __init__(self, services: StudioServices, *, poll_s: float = POLL_S) -> None:
        if not poll_s > 0:
            raise ValueError(f"poll_s must be > 0 s, got {poll_s}")
        self._services = services
        self._poll_s = float(poll_s)
        self._listeners: list[Callable[[], None]] = []
        self._stop = threading.Event()
        self._last: Signature | None = None
        self._thread = threading.Thread(target=self._loop, name="studio-list-watch", daemon=True)

    def on_change(self, listener: Callable[[], None]) -> None:
        self._listeners.append(listener)

    def start(self) -> None:
        self._last = list_signature(self._services)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def poll(self) -> bool:
        """One poll: True (and the listeners ran) when a list changed since the last one."""
        signature = list_signature(self._services)
        if signature == self._last:
            return False
        self._last = signature
        for listener in list(self._listeners):
            try:
                listener()
            except Exception:  # one failing list must not stop the others from refreshing
                _log.exception("list listener %r failed", listener)
        return True

    def _loop(self) -> None:
        while not self._stop.wait(self._poll_s):
            try:
                self.poll()
            except Exception:  # the database may be busy; the next poll tries again
                _log.exception("list poll failed")

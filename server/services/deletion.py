"""Deleting a stored entity: refused while an active job uses it; its rows and files go together or not at all.

The rows are deleted in one write transaction. Inside it each artifact file is first renamed aside
(``<name>.deleting``); if the transaction fails the files are renamed back, and only after the commit are
they removed. A crash between commit and removal leaves ``*.deleting`` files, which the store's orphan
check reports like any other unreferenced file.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.db.models import Artifact, Job
from server.errors import Conflict, NotFound
from server.services.common import ServiceContext

ACTIVE_JOB_STATES = ("queued", "running")
DELETING_SUFFIX = ".deleting"


def _mentions(value: Any, item_id: str) -> bool:
    if isinstance(value, str):
        return value == item_id
    if isinstance(value, dict):
        return any(_mentions(v, item_id) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_mentions(v, item_id) for v in value)
    return False


def refuse_if_in_use(session: Session, item_id: str, *, field: str) -> None:
    """:class:`Conflict` naming ``field`` when a queued or running job's parameters name ``item_id``."""
    for job in session.scalars(select(Job).where(Job.state.in_(ACTIVE_JOB_STATES))):
        if _mentions(job.params, item_id):
            raise Conflict(
                f"job {job.id} ({job.kind}, {job.state}) uses {item_id}",
                field=field,
                allowed="an item no queued or running job uses (wait for the job or cancel it)",
            )


def require_rows(session: Session, model: type[Any], row_ids: Iterable[str], what: str, *, field: str) -> None:
    """:class:`NotFound` naming ``field`` unless every row exists; locks them (FOR UPDATE where supported).

    The other half of :func:`refuse_if_in_use`: run it inside the transaction that inserts the job using the
    rows (``JobManager.submit(check=...)``). On SQLite both transactions take the write lock up front, so
    either the job commits first and the delete sees it (409) or the delete commits first and this sees no
    row (404); never both accepted.
    """
    for row_id in row_ids:
        if session.get(model, row_id, with_for_update=True) is None:
            raise NotFound(f"no {what} {row_id!r}", field=field)


def delete_atomically(service_context: ServiceContext, remove_rows: Callable[[Session], Iterable[str | None]]) -> None:
    """Run ``remove_rows(session)`` (deletes rows, returns the artifact ids they owned) and delete those
    artifacts' rows and files, all in one transaction: on any error nothing is deleted."""
    moved: list[tuple[Path, Path]] = []
    try:
        with service_context.db.write() as session:
            artifact_ids = [a for a in remove_rows(session) if a]
            session.flush()
            for artifact_id in artifact_ids:
                artifact = session.get(Artifact, artifact_id)
                if artifact is None:
                    continue
                path = service_context.store.path_of(artifact)
                session.delete(artifact)
                if path.exists():
                    aside = path.with_name(path.name + DELETING_SUFFIX)
                    path.rename(aside)
                    moved.append((path, aside))
            session.flush()
    except BaseException:
        for path, aside in reversed(moved):
            aside.rename(path)
        raise
    for _, aside in moved:
        aside.unlink(missing_ok=True)

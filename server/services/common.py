"""Pieces shared by the service modules: the context they run in, pages, and error translation."""

from __future__ import annotations

import unicodedata
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from sqlalchemy import func, inspect, select

from learning.errors import LearningError
from server.db.session import Database
from server.errors import Invalid, NotFound, ServerError
from server.settings import Settings
from server.storage import ArtifactStore
from sim.errors import SimError

if TYPE_CHECKING:  # the job manager imports the services' modules at run time, not this one
    from server.jobs.manager import JobManager

T = TypeVar("T")

#: Largest page a list call returns.
MAX_PAGE_SIZE = 500
#: Longest stored display name (dataset, model).
MAX_NAME_LENGTH = 128


@dataclass
class ServiceContext:
    """What every service module works with: settings, database, artifact store and the job manager."""

    settings: Settings
    db: Database
    store: ArtifactStore
    jobs: JobManager


def name_key(name: str) -> str:
    """The form two names are compared in: NFKC, case-folded, without surrounding blanks. Two names
    with the same key look the same to a person (``"A"``, ``" a"``, ``"Ａ"``)."""
    return unicodedata.normalize("NFKC", name).casefold().strip()


def check_name(name: str | None, default: str | None = None) -> str:
    """``name`` (``default`` when None) if it is 1..:data:`MAX_NAME_LENGTH` printable characters, not only
    blanks; else :class:`Invalid` naming ``name``."""
    name = default if name is None else name
    if not isinstance(name, str) or not name.strip() or len(name) > MAX_NAME_LENGTH or not name.isprintable():
        allowed = f"1..{MAX_NAME_LENGTH} printable characters, not only blanks"
        raise Invalid(f"{name!r} is not a usable name", field="name", allowed=allowed)
    return name


@dataclass(frozen=True)
class Page(Generic[T]):
    """One page of a list: ``items`` from ``offset``, ``total`` matching rows overall."""

    items: list[T]
    total: int
    limit: int
    offset: int


def fetch_or_not_found(session: Any, model: type[T], row_id: str, what: str, *, field: str, lock: bool = False) -> T:
    """The ``model`` row with primary key ``row_id``, or :class:`NotFound` naming ``field`` (``lock``: FOR UPDATE)."""
    row: T | None = session.get(model, row_id, with_for_update=lock)
    if row is None:
        raise NotFound(f"no {what} {row_id!r}", field=field)
    return row


def newest_first_page(db: Database, entity: type[T], *, limit: int, offset: int, where: Sequence[Any] = ()) -> Page[T]:
    """One page of ``entity`` rows matching every clause in ``where``, newest first (ties broken by id)."""
    check_page(limit, offset)
    columns = inspect(entity).columns
    query = select(entity)
    if where:
        query = query.where(*where)
    with db.read() as session:
        total = session.scalar(select(func.count()).select_from(query.subquery()))
        items = session.scalars(
            query.order_by(columns["created_at"].desc(), columns["id"]).limit(limit).offset(offset)
        ).all()
    return Page(list(items), int(total or 0), limit, offset)


def check_page(limit: int, offset: int) -> None:
    """Validate list paging arguments."""
    if not 1 <= limit <= MAX_PAGE_SIZE:
        raise Invalid(f"{limit} is out of range", field="limit", allowed=f"1..{MAX_PAGE_SIZE}")
    if offset < 0:
        raise Invalid(f"{offset} is negative", field="offset", allowed=">= 0")


@contextmanager
def domain_errors(prefix: str = "") -> Iterator[None]:
    """Re-raise the pure cores' parameter errors as :class:`Invalid`, keeping their field and range."""
    try:
        yield
    except ServerError:
        raise
    except (SimError, LearningError) as exc:
        field = getattr(exc, "field", None)
        allowed = getattr(exc, "allowed", None)
        message = str(exc)
        # The cores format "field: message (allowed: ...)"; keep only the message part.
        if field and message.startswith(f"{field}: "):
            message = message[len(field) + 2 :]
        if allowed and message.endswith(f" (allowed: {allowed})"):
            message = message[: -len(f" (allowed: {allowed})")]
        if field and prefix:
            field = f"{prefix}.{field}"
        raise Invalid(message, field=field, allowed=allowed) from exc


def check_int(name: str, value: Any, low: int, high: int) -> int:
    """An integer in ``[low, high]`` or :class:`Invalid` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise Invalid(f"must be an integer, got {type(value).__name__}", field=name, allowed=f"{low}..{high}")
    if not low <= value <= high:
        raise Invalid(f"{value} is out of range", field=name, allowed=f"{low}..{high}")
    return value


def check_float(name: str, value: Any, low: float, high: float) -> float:
    """A finite number in ``[low, high]`` or :class:`Invalid` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (low <= float(value) <= high):
        raise Invalid(f"{value!r} is out of range", field=name, allowed=f"[{low:g}, {high:g}]")
    return float(value)


def check_ids(name: str, ids: Sequence[str], *, max_items: int = 100) -> list[str]:
    """A non-empty list of distinct ids, as given.

    A repeat is refused, not dropped, as sweeps and studies refuse repeated axis values: a client that
    names a dataset or recording twice has made a mistake, and silently using it once (or twice) hides it.
    Raises :class:`Invalid` naming ``name`` for an empty, too long or repeating list.
    """
    if not isinstance(ids, (list, tuple)) or not ids:
        raise Invalid("must be a non-empty list of ids", field=name, allowed=f"1..{max_items} ids")
    if len(ids) > max_items:
        raise Invalid(f"{len(ids)} ids given", field=name, allowed=f"1..{max_items} ids")
    seen: set[str] = set()
    for item in map(str, ids):
        if item in seen:
            raise Invalid(f"repeats {item!r}", field=name, allowed="distinct ids")
        seen.add(item)
    return [str(i) for i in ids]


ProgressFn = Callable[[float, str | None], None]

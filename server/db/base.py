"""The declarative base of every table, with constraint naming conventions and shared column types.

Naming conventions make constraint names deterministic, so Alembic autogenerate and SQLite batch
migrations produce the same names on SQLite and PostgreSQL. Every model module in
:mod:`server.db.models` subclasses :class:`Base`.
"""

from __future__ import annotations

import uuid
from datetime import UTC, datetime

from sqlalchemy import DateTime, MetaData, String
from sqlalchemy.engine import Dialect
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column
from sqlalchemy.types import TypeDecorator

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

#: Length of the string primary keys produced by :func:`new_id` (prefix + "_" + 16 hex digits).
ID_LENGTH = 32


def utcnow() -> datetime:
    """The current time, timezone-aware UTC."""
    return datetime.now(UTC)


def new_id(prefix: str) -> str:
    """A random entity id such as ``ds_3f2a...``; the prefix tells the entity kind in logs and URLs."""
    return f"{prefix}_{uuid.uuid4().hex[:16]}"


class UTCDateTime(TypeDecorator[datetime]):
    """A timestamp stored in UTC and always returned timezone-aware (SQLite drops the zone otherwise)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime given to a UTCDateTime column; use server.db.base.utcnow()")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value.astimezone(UTC)


class Base(DeclarativeBase):
    """Declarative base; ``Base.metadata`` is what Alembic compares against the migrations."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)


def id_column(prefix: str) -> Mapped[str]:
    """A string primary key filled by :func:`new_id` with ``prefix``."""
    return mapped_column(String(ID_LENGTH), primary_key=True, default=lambda: new_id(prefix))


def created_at_column() -> Mapped[datetime]:
    """A non-null creation timestamp defaulting to :func:`utcnow`."""
    return mapped_column(UTCDateTime(), nullable=False, default=utcnow)

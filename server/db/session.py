"""Engines and sessions for SQLite (embedded default) and PostgreSQL (psycopg 3).

SQLite is opened in WAL mode with a busy timeout, and the pysqlite driver's own transaction handling is
switched off so that SQLAlchemy emits ``BEGIN`` itself: write sessions start with ``BEGIN IMMEDIATE``,
which takes the write lock up front. Two writers (two processes upgrading the database, a job heartbeat
and an API request) then queue on ``busy_timeout`` instead of deadlocking on a read-to-write lock upgrade.
Read sessions use a deferred ``BEGIN`` so readers never wait for writers under WAL.

Usage::

    db = Database.from_settings(settings)
    with db.write() as session:      # commits on success, rolls back on error
        session.add(row)
    with db.read() as session:
        session.scalars(select(Row)).all()
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from server.settings import normalize_database_url

if TYPE_CHECKING:
    from server.settings import Settings

#: How long an SQLite connection waits for a lock before failing, ms.
SQLITE_BUSY_TIMEOUT_MS = 30_000
#: Execution option selecting the SQLite BEGIN flavour of a connection ("IMMEDIATE" or "DEFERRED").
_BEGIN_OPTION = "liveline_sqlite_begin"


def is_sqlite(url: str) -> bool:
    return make_url(url).get_backend_name() == "sqlite"


def make_engine(url: str, *, echo: bool = False) -> Engine:
    """Create an engine for ``url`` with the pragmas and transaction behaviour described above.

    For a file SQLite URL the parent directory is created. Connections begin ``IMMEDIATE`` unless the
    engine is derived with ``execution_options(liveline_sqlite_begin="DEFERRED")`` (see :class:`Database`).
    """
    url = normalize_database_url(url)
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        return create_engine(url, echo=echo, pool_pre_ping=True)
    if parsed.database and parsed.database != ":memory:":
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(
        url, echo=echo, connect_args={"check_same_thread": False, "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000}
    )

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let SQLAlchemy emit BEGIN itself (pysqlite would otherwise start deferred transactions lazily).
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        try:
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA synchronous=NORMAL")
        finally:
            cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Any) -> None:
        mode = connection.get_execution_options().get(_BEGIN_OPTION, "IMMEDIATE")
        connection.exec_driver_sql(f"BEGIN {mode}")

    return engine


class Database:
    """An engine plus write and read session factories.

    Attributes:
        engine: the engine (write transactions on SQLite begin IMMEDIATE).
        url: the normalised database URL.
    """

    def __init__(self, url: str, *, echo: bool = False) -> None:
        self.url = normalize_database_url(url)
        self.engine = make_engine(self.url, echo=echo)
        self._write = sessionmaker(bind=self.engine, expire_on_commit=False)
        read_engine = self.engine.execution_options(**{_BEGIN_OPTION: "DEFERRED"})
        self._read = sessionmaker(bind=read_engine, expire_on_commit=False)

    @classmethod
    def from_settings(cls, settings: Settings) -> Database:
        return cls(settings.resolved_database_url)

    @property
    def is_sqlite(self) -> bool:
        return is_sqlite(self.url)

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A session in a write transaction: commits when the block succeeds, rolls back on error."""
        with self._write() as session, session.begin():
            yield session

    @contextmanager
    def joined(self, session: Session | None) -> Iterator[Session]:
        """``session`` when given (the caller's transaction decides), else a new :meth:`write` transaction."""
        if session is not None:
            yield session
            return
        with self.write() as own:
            yield own

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A session for reads only (a deferred transaction on SQLite); rolled back at the end."""
        with self._read() as session:
            yield session

    def write_problem(self) -> str | None:
        """Why the database cannot take writes now, or ``None``.

        SQLite: the file and its directory (for the journal) must be writable. PostgreSQL: the session
        must not be read-only (a hot standby or ``default_transaction_read_only``).
        """
        try:
            if self.is_sqlite:
                path = make_url(self.url).database
                if not path or path == ":memory:":
                    return None
                for target in (Path(path), Path(path).parent):
                    if target.exists() and not os.access(target, os.W_OK):
                        return f"the database file {target} is read-only"
                return None
            with self.engine.connect() as connection:
                read_only = connection.exec_driver_sql("SHOW transaction_read_only").scalar()
            return "the database is read-only" if read_only == "on" else None
        except Exception as exc:
            return f"the database cannot be reached ({type(exc).__name__})"

    def create_all(self) -> None:
        """Create every table from the models (tests only; real databases are upgraded with Alembic)."""
        from server.db.models import Base  # imports every model module so metadata is complete

        Base.metadata.create_all(self.engine)

    def dispose(self) -> None:
        self.engine.dispose()

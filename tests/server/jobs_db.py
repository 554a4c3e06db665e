"""Databases for the job tests: a temporary SQLite file, and PostgreSQL when LIVELINE_TEST_DATABASE_URL is set.

On PostgreSQL each database gets a private schema (via ``search_path``) that is dropped afterwards, so
tests running at the same time on the shared test database never see each other's rows.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import create_engine, text

from server.db.session import Database
from server.settings import normalize_database_url

PG_ENV = "LIVELINE_TEST_DATABASE_URL"


@contextmanager
def sqlite_database(directory: Path) -> Iterator[Database]:
    db = Database(f"sqlite:///{directory / 'jobs.sqlite3'}")
    db.create_all()
    try:
        yield db
    finally:
        db.dispose()


@contextmanager
def postgres_schema_url(url: str, *, prefix: str = "jobs_test") -> Iterator[str]:
    """``url`` with a private, fresh schema as its ``search_path``; the schema is dropped afterwards."""
    url = normalize_database_url(url)
    schema = f"{prefix}_{uuid.uuid4().hex[:10]}"
    admin = create_engine(url)
    with admin.begin() as conn:
        conn.execute(text(f"CREATE SCHEMA {schema}"))
    separator = "&" if "?" in url else "?"
    try:
        yield f"{url}{separator}options=-csearch_path%3D{schema}"
    finally:
        with admin.begin() as conn:
            conn.execute(text(f"DROP SCHEMA {schema} CASCADE"))
        admin.dispose()


@contextmanager
def postgres_database(url: str) -> Iterator[Database]:
    with postgres_schema_url(url) as schema_url:
        db = Database(schema_url)
        try:
            db.create_all()
            yield db
        finally:
            db.dispose()


def postgres_url() -> str | None:
    return os.environ.get(PG_ENV) or None

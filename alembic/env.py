"""Alembic environment: the URL comes from :class:`server.settings.Settings`, the engine from
:func:`server.db.session.make_engine` (so SQLite upgrades run in ``BEGIN IMMEDIATE`` transactions and
cannot deadlock with a concurrent writer).

A caller that already has a connection (``server.db.migrate.upgrade``) passes it as
``config.attributes["connection"]``; otherwise ``sqlalchemy.url`` in the config, then the settings, decide.
"""

from __future__ import annotations

from sqlalchemy.engine import Connection

from alembic import context
from server.db.models import Base
from server.db.session import is_sqlite, make_engine
from server.settings import Settings

config = context.config
target_metadata = Base.metadata


def _url() -> str:
    return config.get_main_option("sqlalchemy.url") or Settings().resolved_database_url


def _configure(connection: Connection) -> None:
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        render_as_batch=connection.dialect.name == "sqlite",
        compare_type=True,
    )


def run_migrations_offline() -> None:
    url = _url()
    context.configure(url=url, target_metadata=target_metadata, literal_binds=True, render_as_batch=is_sqlite(url))
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _configure(connection)
        with context.begin_transaction():
            context.run_migrations()
        return
    engine = make_engine(_url())
    try:
        with engine.connect() as connection:
            _configure(connection)
            with context.begin_transaction():
                context.run_migrations()
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()

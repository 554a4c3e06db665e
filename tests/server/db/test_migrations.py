"""Alembic migrations: they build the schema from nothing, agree with the models, and upgrade safely."""

from __future__ import annotations

import threading
from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from alembic import command
from server.db.migrate import alembic_config, current_revision, head_revision, upgrade
from server.db.models import Base
from server.db.session import Database


def _db(tmp_path: Path, name: str = "m.sqlite3") -> Database:
    return Database(f"sqlite:///{tmp_path / name}")


def test_upgrade_creates_every_model_table(tmp_path):
    db = _db(tmp_path)
    upgrade(db.engine)
    assert current_revision(db.engine) == head_revision()
    assert set(Base.metadata.tables) <= set(inspect(db.engine).get_table_names())


def test_models_and_migrations_agree(tmp_path):
    db = _db(tmp_path)
    upgrade(db.engine)
    with db.engine.connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True, "compare_server_default": True})
        diff = compare_metadata(context, Base.metadata)
    assert diff == [], f"models differ from the migrations: {diff}"


def test_upgrade_is_idempotent_and_downgrade_round_trips(tmp_path):
    db = _db(tmp_path)
    upgrade(db.engine)
    upgrade(db.engine)
    config = alembic_config(db.url)
    command.downgrade(config, "base")
    assert [t for t in inspect(db.engine).get_table_names() if t != "alembic_version"] == []
    upgrade(db.engine)
    assert current_revision(db.engine) == head_revision()


def test_concurrent_upgrades_do_not_deadlock(tmp_path):
    """Two processes starting at once both upgrade: BEGIN IMMEDIATE serialises them; both succeed."""
    errors: list[BaseException] = []
    databases = [_db(tmp_path, "shared.sqlite3") for _ in range(3)]

    def run(db: Database) -> None:
        try:
            upgrade(db.engine)
        except BaseException as exc:  # collected and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(db,)) for db in databases]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert current_revision(databases[0].engine) == head_revision()

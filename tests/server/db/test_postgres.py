"""The storage and migration tests on a real PostgreSQL server (``LIVELINE_TEST_DATABASE_URL``).

``.ci/run`` starts a throw-away server and sets the variable. Each test gets a fresh schema (dropped
afterwards), so the database named in the URL is never left changed.
"""

from __future__ import annotations

import os
import uuid

import pytest
from sqlalchemy import text

from server.db.session import Database
from tests.server import test_storage

URL = os.environ.get("LIVELINE_TEST_DATABASE_URL", "")
if not URL:
    print("tests/server/db/test_postgres.py: skipped, LIVELINE_TEST_DATABASE_URL is not set")
pytestmark = [
    pytest.mark.postgres,
    pytest.mark.skipif(not URL, reason="LIVELINE_TEST_DATABASE_URL is not set (see .ci/run)"),
]


@pytest.fixture
def db():
    schema = f"t_{uuid.uuid4().hex[:12]}"
    admin = Database(URL)
    with admin.engine.begin() as connection:
        connection.execute(text(f'CREATE SCHEMA "{schema}"'))
    database = Database(URL)

    from sqlalchemy import event

    @event.listens_for(database.engine, "connect")
    def _search_path(dbapi_connection, _record):
        with dbapi_connection.cursor() as cursor:
            cursor.execute(f'SET search_path TO "{schema}"')
        dbapi_connection.commit()

    database.create_all()
    try:
        yield database
    finally:
        database.dispose()
        with admin.engine.begin() as connection:
            connection.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


store = test_storage.store

test_put_bytes_records_sha256_and_size_and_leaves_no_temp_files = (
    test_storage.test_put_bytes_records_sha256_and_size_and_leaves_no_temp_files
)
test_names_are_generated_server_side = test_storage.test_names_are_generated_server_side
test_tampered_file_fails_its_checksum = test_storage.test_tampered_file_fails_its_checksum
test_arrays_round_trip_and_object_arrays_are_refused = test_storage.test_arrays_round_trip_and_object_arrays_are_refused
test_failed_transaction_leaves_only_an_orphan_file_never_a_row_without_file = (
    test_storage.test_failed_transaction_leaves_only_an_orphan_file_never_a_row_without_file
)
test_timestamps_come_back_timezone_aware_utc = test_storage.test_timestamps_come_back_timezone_aware_utc
test_concurrent_writers_serialise_without_deadlock = test_storage.test_concurrent_writers_serialise_without_deadlock


def test_migrations_agree_with_models_on_postgres(db):
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    from server.db.migrate import upgrade
    from server.db.models import Base

    Base.metadata.drop_all(db.engine)
    upgrade(db.engine)
    with db.engine.connect() as connection:
        diff = compare_metadata(MigrationContext.configure(connection, opts={"compare_type": True}), Base.metadata)
    assert diff == []

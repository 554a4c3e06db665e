"""Artifact store and database sessions: atomic checksummed files, no pickle, WAL and BEGIN IMMEDIATE.

The tests take a ``db`` fixture so tests/server/db/test_postgres.py runs the database ones on PostgreSQL.
"""

from __future__ import annotations

import hashlib
import threading
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import select, text

from server.db.models import Artifact, LineTypeRow
from server.db.session import Database
from server.errors import Conflict, Invalid
from server.storage import ArtifactStore


@pytest.fixture
def db(tmp_path: Path):
    database = Database(f"sqlite:///{tmp_path / 'db.sqlite3'}")
    database.create_all()
    yield database
    database.dispose()


@pytest.fixture
def store(tmp_path: Path) -> ArtifactStore:
    return ArtifactStore(tmp_path / "artifacts")


def test_put_bytes_records_sha256_and_size_and_leaves_no_temp_files(db, store):
    data = b"liveline" * 1000
    with db.write() as session:
        artifact = store.put_bytes(session, "export", ".csv", data)
    with db.read() as session:
        row = session.get(Artifact, artifact.id)
    assert row.sha256 == hashlib.sha256(data).hexdigest() and row.size_bytes == len(data)
    assert store.path_of(row).read_bytes() == data
    assert not [p for p in store.path_of(row).parent.iterdir() if p.name.startswith(".tmp-")]
    assert store.verify(row)


def test_names_are_generated_server_side(db, store):
    with db.write() as session:
        artifact = store.put_bytes(session, "figure", ".png", b"\x89PNG")
    assert artifact.relpath.startswith("figure/") and artifact.id in artifact.relpath
    with pytest.raises(Invalid), db.write() as session:
        store.put_bytes(session, "../etc", ".png", b"x")
    with pytest.raises(Invalid), db.write() as session:
        store.put_bytes(session, "figure", "/../../x", b"x")


def test_relpath_escaping_the_store_is_refused(store):
    rogue = Artifact(
        id="art_rogue", kind="export", relpath="../../etc/passwd", media_type="text/csv", size_bytes=1, sha256="0" * 64
    )
    with pytest.raises(Conflict):
        store.path_of(rogue)


def test_tampered_file_fails_its_checksum(db, store):
    with db.write() as session:
        artifact = store.put_arrays(session, "trace", {"time_s": np.arange(5.0)})
    path = store.path_of(artifact)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    assert not store.verify(artifact)
    with pytest.raises(Conflict, match="checksum"):
        store.load_arrays(artifact)


def test_arrays_round_trip_and_object_arrays_are_refused(db, store):
    arrays = {"wrench": np.random.default_rng(0).normal(size=(7, 6)), "label": np.arange(7)}
    with db.write() as session:
        artifact = store.put_arrays(session, "trace", arrays)
    loaded = store.load_arrays(artifact)
    assert set(loaded) == set(arrays) and np.array_equal(loaded["wrench"], arrays["wrench"])
    with pytest.raises(Invalid, match="object"), db.write() as session:
        store.put_arrays(session, "trace", {"bad": np.array([{"a": 1}], dtype=object)})


def test_failed_transaction_leaves_only_an_orphan_file_never_a_row_without_file(db, store):
    with pytest.raises(RuntimeError), db.write() as session:
        store.put_bytes(session, "export", ".csv", b"a,b\n")
        raise RuntimeError("crash before commit")
    with db.read() as session:
        rows = session.scalars(select(Artifact)).all()
    assert rows == []
    assert len(store.orphans(set())) == 1


def test_adopt_moves_only_scratch_files(db, store, tmp_path):
    outside = tmp_path / "outside.json"
    outside.write_text("{}")
    with pytest.raises(Invalid), db.write() as session:
        store.adopt(session, "dataset", outside)
    with store.scratch_dir() as scratch:
        (scratch / "d.json").write_text('{"a": 1}')
        with db.write() as session:
            artifact = store.adopt(session, "dataset", scratch / "d.json")
    assert store.read_bytes(artifact) == b'{"a": 1}' and not scratch.exists()


def test_timestamps_come_back_timezone_aware_utc(db):
    with db.write() as session:
        row = LineTypeRow(
            name="tz",
            outer_diameter_mm=18,
            bending_stiffness_Nm2=1,
            linear_density_kg_m=0.5,
            friction=0.3,
            clearance_mm=1,
            sleeve_length_mm=80,
        )
        session.add(row)
    with db.read() as session:
        stored = session.scalar(select(LineTypeRow).where(LineTypeRow.name == "tz"))
    assert stored.created_at.tzinfo is not None
    assert abs((datetime.now(UTC) - stored.created_at).total_seconds()) < 60


def test_concurrent_writers_serialise_without_deadlock(db):
    """Read-then-write transactions from many threads queue (BEGIN IMMEDIATE on SQLite, the row lock of
    SELECT ... FOR UPDATE on PostgreSQL); none fails and no update is lost."""
    with db.write() as session:
        session.add(
            LineTypeRow(
                name="counter",
                outer_diameter_mm=18,
                bending_stiffness_Nm2=0.0 + 1,
                linear_density_kg_m=0.5,
                friction=0.0,
                clearance_mm=1,
                sleeve_length_mm=80,
            )
        )
    errors: list[BaseException] = []

    def bump() -> None:
        try:
            for _ in range(10):
                with db.write() as session:
                    row = session.scalar(select(LineTypeRow).where(LineTypeRow.name == "counter").with_for_update())
                    row.friction = row.friction + 0.01
        except BaseException as exc:  # collected and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=bump) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    with db.read() as session:
        value = session.scalar(select(LineTypeRow.friction).where(LineTypeRow.name == "counter"))
    assert value == pytest.approx(0.40)


def test_sqlite_uses_wal(db):
    if not db.is_sqlite:
        pytest.skip("SQLite only")
    with db.read() as session:
        assert session.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert session.execute(text("PRAGMA foreign_keys")).scalar() == 1

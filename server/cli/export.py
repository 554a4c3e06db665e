"""``liveline export``: write a dataset as a LeRobot v3.0 folder, robomimic HDF5, Parquet or CSV.

A read-only command: it never creates or migrates a database. DATASET is a dataset file when one exists at that
path; otherwise an id looked up in the configured store, but only when that store already exists and is migrated
(``liveline serve`` / ``make run`` create it).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sqlite3
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm import tqdm

from server.errors import Invalid, NotFound

if TYPE_CHECKING:
    from server.services import Services

FORMATS = ("lerobot", "parquet", "csv", "hdf5")


def check_out_dir(out: Path, fmt: str) -> None:
    """Refuse an ``--out`` that cannot become the output directory, before any work is done.

    ``out`` must be a directory or absent (lerobot: empty or absent), every existing ancestor a directory, and
    the nearest existing one writable (the missing ones are created).

    Raises:
        Invalid: ``field="out"`` naming the path and what is wrong.
    """
    allowed = "an empty or new directory" if fmt == "lerobot" else "a directory, or a new one under a writable one"
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise Invalid(f"{out} exists and is not a directory", field="out", allowed=allowed)
        if fmt == "lerobot" and any(out.iterdir()):
            raise Invalid(f"{out} is not empty", field="out", allowed=allowed)
        if not os.access(out, os.W_OK | os.X_OK):
            raise Invalid(f"{out} is not writable", field="out", allowed=allowed)
        return
    parent = out.absolute().parent
    while not (parent.exists() or parent.is_symlink()):
        parent = parent.parent
    if not parent.is_dir():
        raise Invalid(f"{parent} is not a directory, so {out} cannot be created", field="out", allowed=allowed)
    # os.access says yes to root on read-only mounts and /proc: create (and remove) a directory to be sure.
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".liveline-out-check-", dir=parent))
    except OSError as exc:
        raise Invalid(f"{out} cannot be created under {parent}: {exc.strerror}", field="out", allowed=allowed) from None


def _no_such(spec: str, why: str) -> NotFound:
    return NotFound(f"no such dataset file or dataset id {spec!r} ({why})", field="dataset")


def _sqlite_is_migrated(path: Path) -> bool:
    """True when the SQLite file at ``path`` has an Alembic revision; opened read-only, so nothing is written."""
    try:
        with contextlib.closing(sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)) as connection:
            return connection.execute("SELECT version_num FROM alembic_version").fetchone() is not None
    except sqlite3.Error:  # not a database, or no alembic_version table
        return False


def open_existing_store(spec: str) -> Services:
    """The services over the configured store, only if it already exists and is migrated (read-only use).

    Nothing is created: an SQLite file that is absent, or a database without the Alembic tables, raises.

    Raises:
        NotFound: ``field="dataset"``, saying which store was looked in and why it has no datasets.
    """
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import SQLAlchemyError

    from server.db.migrate import current_revision
    from server.db.session import Database, is_sqlite
    from server.jobs.executors import ThreadExecutor
    from server.services import Services
    from server.settings import Settings

    settings = Settings()
    url = settings.resolved_database_url
    if is_sqlite(url):
        database = make_url(url).database
        if not database or database == ":memory:" or not Path(database).is_file():
            raise _no_such(spec, f"no file of that name, and no database at {database}")
        if not _sqlite_is_migrated(Path(database)):  # asked read-only: the engine's WAL pragma would write
            raise _no_such(spec, "no file of that name, and the database is not set up: run `liveline serve` once")
    if not settings.artifacts_dir.is_dir():
        raise _no_such(spec, f"no file of that name, and no artifact store at {settings.artifacts_dir}")
    db = Database(url)
    try:
        revision = current_revision(db.engine)
    except (SQLAlchemyError, OSError) as exc:  # an unreachable server is a user's setting, not a bug
        db.dispose()
        raise _no_such(
            spec, f"no file of that name, and the database cannot be reached: {type(exc).__name__}"
        ) from None
    if revision is None:
        db.dispose()
        raise _no_such(spec, "no file of that name, and the database is not set up: run `liveline serve` once")
    return Services(settings, db=db, executor=ThreadExecutor())  # reads only: no job runs


def _load(spec: str) -> tuple[Any, dict[str, Any], str, str | None]:
    """``(dataset, traces, name, dataset_id)`` of a dataset ``.npz`` path or a dataset id in the store.

    Raises:
        NotFound: neither an existing file nor an id in an existing, migrated store.
        LearningError: the file is not a readable dataset.
    """
    from server.exports.source import load_file, load_stored

    path = Path(spec)
    if not path.exists() and not path.suffix and Path(f"{spec}.npz").is_file():
        path = Path(f"{spec}.npz")  # a base name, as the other commands accept it
    if path.exists():
        dataset, traces, name = load_file(path)
        return dataset, traces, name, None
    if path.suffix == ".npz":  # ids never end in .npz: a missing file, not a store lookup
        raise _no_such(spec, "no file of that name")
    services = open_existing_store(spec)
    try:
        dataset, traces, name = load_stored(services, spec)
    except NotFound:
        raise _no_such(spec, "no file of that name, and no dataset with that id in the store") from None
    finally:
        services.close()
    return dataset, traces, name, spec


def _export(args: argparse.Namespace) -> int:
    from server.exports import build, write_export

    # Both checks come before the progress bar, so that a mistake prints one error line and nothing else.
    check_out_dir(args.out, args.format)
    dataset, traces, name, dataset_id = _load(args.dataset)
    with tqdm(total=3, initial=1, desc="export", unit="step", file=sys.stderr, disable=args.quiet) as bar:
        bar.set_postfix_str("building the 15 Hz frames" if args.rate == "frames" else "building the 1 kHz frames")
        with tqdm(desc="recordings", unit="rec", file=sys.stderr, leave=False, disable=args.quiet) as inner:

            def progress(done: int, total: int) -> None:
                inner.total = total
                inner.update(done - inner.n)

            table = build(dataset, args.rate, traces, dataset_id=dataset_id, progress=progress)
        bar.update(1)
        bar.set_postfix_str(f"writing {args.format}")
        stem = dataset_id or Path(args.dataset).stem
        try:
            paths = write_export(table, args.format, args.out, stem=f"{stem}-1khz" if args.rate == "raw" else stem)
        except OSError as exc:  # the disk filled up, or --out changed under us since the check
            raise Invalid(f"cannot write {args.out}: {exc}", field="out") from None
        bar.update(1)
    summary = {
        "dataset": name,
        "format": args.format,
        "rate": args.rate,
        "fps": table.fps,
        "frames": len(table),
        "episodes": len(table.episodes),
        "written": [str(p) for p in paths],
    }
    print(json.dumps(summary, indent=2) if args.json else f"wrote {', '.join(summary['written'])}: "
          f"{summary['frames']} frames in {summary['episodes']} episodes at {table.fps:g} Hz")  # fmt: skip
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "export",
        help="export a dataset as LeRobot v3.0, robomimic HDF5, Parquet or CSV",
        description="Export a dataset: one episode per continuous take, with provenance (line type, protocol, "
        "seeds, code version, frame and units) in every format. DATASET is a dataset id in the server's "
        "database (LIVELINE_* settings) or a dataset .npz file from `liveline probe`.",
    )
    p.add_argument("dataset", metavar="DATASET", help="dataset id, or path to a dataset .npz (manifest beside it)")
    p.add_argument("--format", required=True, choices=FORMATS, help="output format")
    p.add_argument("--out", required=True, type=Path, help="output directory (lerobot: the dataset folder itself)")
    p.add_argument(
        "--rate",
        default="frames",
        choices=("frames", "raw"),
        help="frames: the 15 Hz feature samples (default); raw: the takes' 1 kHz record (needs stored traces)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_export)

"""Helpers of the hostile-input tests: a snapshot of everything the server stores, and hostile uploads."""

from __future__ import annotations

import base64
import hashlib
import io
import json
import struct
import zipfile
from pathlib import Path
from typing import Any

from sqlalchemy import inspect, text

from learning import safe_npz
from server.services import Services

#: A running job's lease, renewed by the server's own heartbeat whatever the requests do.
_LIVENESS_COLUMNS = frozenset({"lease_expires_at", "heartbeat_at"})


def stored_state(services: Services) -> dict[str, Any]:
    """Every row of every table and every file (relative path -> sha256) under the artifact directory.

    The SQLite file itself is not compared byte for byte: SQLite may rewrite pages on a read-only
    transaction (WAL checkpoints); the rows are what a write would change. A running job's lease
    columns are left out (the server renews them on its own).
    """
    rows: dict[str, list[tuple[Any, ...]]] = {}
    with services.db.engine.connect() as connection:
        inspector = inspect(connection)
        for table in sorted(inspector.get_table_names()):
            columns = [c["name"] for c in inspector.get_columns(table) if c["name"] not in _LIVENESS_COLUMNS]
            names = ", ".join(f'"{c}"' for c in columns)
            result = connection.execute(text(f'SELECT {names} FROM "{table}"'))
            rows[table] = sorted((tuple(repr(v) for v in row) for row in result), key=repr)
    root = Path(services.settings.artifacts_dir)
    files = {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }
    return {"rows": rows, "files": files}


def npy_header_only(dtype: str, shape: tuple[int, ...]) -> bytes:
    """A ``.npy`` (1.0) header promising ``shape`` of ``dtype`` with no data after it."""
    header = repr({"descr": dtype, "fortran_order": False, "shape": shape}).encode("latin1")
    header += b" " * (63 - (len(header) + 10) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header


def hostile_dataset_upload(line_dtype: str, n: int, *, fill: bool = False) -> dict[str, Any]:
    """A dataset upload body whose ``line`` column declares ``line_dtype`` × ``n`` (tiny when compressed).

    With ``fill`` the column's (zero) data is present, so only a size check can refuse it.
    """
    import numpy as np

    columns = {
        "X": np.zeros((n, 5)),
        "y": np.ones(n, dtype=np.int64),
        "case": np.ones(n, dtype=np.int64),
        "recording": np.array(["r"] * n),
        "time_s": np.zeros(n),
        "source": np.array(["measured"] * n),
        "flagged": np.zeros(n, dtype=bool),
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, arr in columns.items():
            member = io.BytesIO()
            np.save(member, arr, allow_pickle=False)
            archive.writestr(f"{name}.npy", member.getvalue())
        with archive.open("line.npy", "w", force_zip64=True) as fh:
            fh.write(npy_header_only(line_dtype, (n,)))
            if fill:
                itemsize = np.dtype(line_dtype).itemsize
                zeros = b"\0" * (1 << 20)
                left = itemsize * n
                while left > 0:
                    fh.write(zeros[: min(left, len(zeros))])
                    left -= len(zeros)
    data = buf.getvalue()
    manifest = {
        "format": "liveline-dataset",
        "format_version": 1,
        "n_samples": n,
        "meta": {},
        "npz_sha256": safe_npz.sha256_hex(data),
    }
    return {"npz_base64": base64.b64encode(data).decode(), "manifest": manifest}


def upload_body(npz_path: Path, **manifest_changes: Any) -> dict[str, Any]:
    """An upload body of the pair at ``npz_path`` with top-level manifest keys replaced."""
    manifest = json.loads(npz_path.with_suffix(".json").read_text())
    manifest.update(manifest_changes)
    return {"npz_base64": base64.b64encode(npz_path.read_bytes()).decode(), "manifest": manifest}

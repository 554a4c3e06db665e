"""The artifact store: files under ``<data_dir>/artifacts``, written atomically, checksummed in the DB.

Every file is written to a temporary name in its final directory, flushed, fsynced and ``os.replace``d,
so a crash leaves either no file or a complete one. File names are generated here from a fresh artifact
id; no client-supplied name or path ever reaches the filesystem. The sha256 and size go into an
:class:`~server.db.models.Artifact` row added to the caller's session, so the row and the rest of the
caller's transaction commit together (a file without a row is an orphan that :meth:`ArtifactStore.orphans`
lists; a row without a file cannot happen because the file is in place before the row is flushed).
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from sqlalchemy.orm import Session

from learning.safe_npz import atomic_write_bytes
from server.db.base import new_id
from server.db.models.artifact import ARTIFACT_KINDS, Artifact
from server.errors import Conflict, Invalid, NotFound, ServerError

#: Media types by file suffix.
MEDIA_TYPES = {
    ".npz": "application/octet-stream",
    ".json": "application/json",
    ".parquet": "application/vnd.apache.parquet",
    ".csv": "text/csv",
    ".zip": "application/zip",
    ".png": "image/png",
}
_CHUNK_BYTES = 1 << 20


class StorageUnavailable(ServerError):
    """The artifact store or the database cannot be written now (HTTP 503; retry when fixed)."""


def sha256_file(path: Path) -> str:
    """Hex sha256 of a file's content."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(_CHUNK_BYTES), b""):
            digest.update(block)
    return digest.hexdigest()


class ArtifactStore:
    """Files of one data directory.

    Args:
        root: the store root (``Settings.artifacts_dir``); created when missing.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root).resolve()
        self.root.mkdir(mode=0o700, parents=True, exist_ok=True)  # private when new; an existing one keeps its mode
        self._scratch = self.root / ".scratch"
        self._scratch.mkdir(exist_ok=True)

    def write_problem(self) -> str | None:
        """Why a file cannot be written into the store now (read-only, full, missing), or ``None``.

        Creates and removes a probe file in the scratch directory, so the answer is the filesystem's.
        """
        try:
            self._scratch.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(prefix="probe-", dir=self._scratch)
            try:
                os.write(fd, b"\0")
            finally:
                os.close(fd)
                os.unlink(probe)
        except OSError as exc:
            return f"the artifact store {self.root} cannot be written ({exc.strerror or exc})"
        return None

    def _relpath(self, kind: str, artifact_id: str, suffix: str) -> str:
        if kind not in ARTIFACT_KINDS:
            raise Invalid(f"unknown artifact kind {kind!r}", field="kind", allowed=", ".join(ARTIFACT_KINDS))
        if suffix not in MEDIA_TYPES:
            raise Invalid(f"unsupported suffix {suffix!r}", field="suffix", allowed=", ".join(MEDIA_TYPES))
        return f"{kind}/{artifact_id[-2:]}/{artifact_id}{suffix}"

    def path_of(self, artifact: Artifact) -> Path:
        """Absolute path of a stored artifact (only ever built from the row's server-made relpath)."""
        path = (self.root / artifact.relpath).resolve()
        if self.root not in path.parents:
            raise Conflict(f"artifact {artifact.id} points outside the store", field="relpath")
        return path

    def _register(self, session: Session, kind: str, artifact_id: str, relpath: str, final: Path) -> Artifact:
        artifact = Artifact(
            id=artifact_id,
            kind=kind,
            relpath=relpath,
            media_type=MEDIA_TYPES[final.suffix],
            size_bytes=final.stat().st_size,
            sha256=sha256_file(final),
        )
        session.add(artifact)
        session.flush()
        return artifact

    def put_bytes(self, session: Session, kind: str, suffix: str, data: bytes) -> Artifact:
        """Store ``data`` as a new artifact of ``kind`` with file suffix ``suffix`` (``.npz``, ``.json``…)."""
        artifact_id = new_id("art")
        relpath = self._relpath(kind, artifact_id, suffix)
        final = self.root / relpath
        atomic_write_bytes(final, data)
        return self._register(session, kind, artifact_id, relpath, final)

    def put_arrays(self, session: Session, kind: str, arrays: Mapping[str, np.ndarray]) -> Artifact:
        """Store named numeric arrays as an uncompressed npz (no object arrays, so it loads without pickle)."""
        for name, value in arrays.items():
            if np.asarray(value).dtype.hasobject:
                raise Invalid(f"array {name!r} has dtype object", field=name, allowed="numeric or string arrays")
        buffer = io.BytesIO()
        # numpy's stub lets any keyword be ``allow_pickle``; these keywords are array names.
        np.savez(buffer, **{name: np.asarray(value) for name, value in arrays.items()})  # type: ignore[arg-type]
        return self.put_bytes(session, kind, ".npz", buffer.getvalue())

    def adopt(self, session: Session, kind: str, source: Path) -> Artifact:
        """Move a complete file from :meth:`scratch_dir` into the store as a new artifact (atomic rename)."""
        source = Path(source).resolve()
        if self._scratch not in source.parents:
            raise Invalid("only files written in the store's scratch directory can be adopted", field="source")
        artifact_id = new_id("art")
        relpath = self._relpath(kind, artifact_id, source.suffix)
        final = self.root / relpath
        final.parent.mkdir(parents=True, exist_ok=True)
        with open(source, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(source, final)
        return self._register(session, kind, artifact_id, relpath, final)

    @contextmanager
    def scratch_dir(self) -> Iterator[Path]:
        """A private directory on the store's filesystem for writers that need a path; removed afterwards."""
        path = Path(tempfile.mkdtemp(prefix="job-", dir=self._scratch))
        try:
            yield path
        finally:
            shutil.rmtree(path, ignore_errors=True)

    def read_bytes(self, artifact: Artifact, *, verify: bool = True) -> bytes:
        """The artifact's content; with ``verify`` the sha256 must match the row."""
        path = self.path_of(artifact)
        if not path.exists():
            raise NotFound(f"file of artifact {artifact.id} is missing", field="artifact_id")
        data = path.read_bytes()
        if verify and hashlib.sha256(data).hexdigest() != artifact.sha256:
            raise Conflict(f"artifact {artifact.id} fails its checksum", field="artifact_id")
        return data

    def load_arrays(self, artifact: Artifact) -> dict[str, np.ndarray]:
        """Arrays of an npz artifact, loaded without pickle after the checksum check."""
        data = self.read_bytes(artifact)
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            return {name: npz[name] for name in npz.files}

    def verify(self, artifact: Artifact) -> bool:
        """Whether the file exists and matches its recorded size and sha256."""
        path = self.path_of(artifact)
        return path.exists() and path.stat().st_size == artifact.size_bytes and sha256_file(path) == artifact.sha256

    def delete(self, session: Session, artifact: Artifact) -> None:
        """Remove the row (in the caller's transaction) and then the file."""
        path = self.path_of(artifact)
        session.delete(artifact)
        session.flush()
        path.unlink(missing_ok=True)

    def orphans(self, known_relpaths: set[str]) -> list[Path]:
        """Files in the store that no artifact row references (left by a crash between write and commit)."""
        found = []
        for path in self.root.rglob("*"):
            if path.is_file() and self._scratch not in path.parents:
                rel = path.relative_to(self.root).as_posix()
                if rel not in known_relpaths:
                    found.append(path)
        return sorted(found)

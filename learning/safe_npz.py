"""Safe ``.npz`` + JSON manifest files: atomic writes and no-pickle, size-checked reads.

Shared by :mod:`learning.dataset` and :mod:`learning.model_file`. Reading never unpickles: each member's
``.npy`` header is parsed first and object dtypes, oversized shapes and unknown members are refused
before any data is read, so an upload cannot execute code or allocate without bound: the bytes an array
would take (item size × element count, from the header) are bounded per member and over the archive, and
text columns are bounded in characters per item.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import zipfile
from collections.abc import Mapping
from collections.abc import Set as AbstractSet
from pathlib import Path
from typing import Any

import numpy as np

from learning.errors import InvalidInputError

_HEADER_READERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
#: Default bound on the decoded arrays of one archive, bytes (a 100 000-sample dataset needs about 40 MB).
MAX_ARRAY_BYTES = 128 * 1024 * 1024
#: Default bound on one item of a text column, characters (the longest stored name is 128 characters).
MAX_STR_CHARS = 128
#: zlib level of compressed archives: level 1 writes a 500 000-sample dataset in ~0.9 s (level 6, numpy's
#: ``savez_compressed``, in ~1.5 s) for a file 4 % larger; loading costs the same at every level.
COMPRESS_LEVEL = 1


def file_pair(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """``(base.npz, base.json)`` for ``base``, ``base.npz`` or ``base.json``."""
    p = Path(path)
    if p.suffix in (".npz", ".json"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".npz"), p.with_name(p.name + ".json")


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _umask() -> int:
    """The process's file-mode creation mask, read without changing it (``os.umask`` would, for every thread)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # no /proc (not Linux): the only portable way to read it
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temp file in ``path``'s directory, fsync it, then ``os.replace`` it onto ``path``.

    The file gets the mode a plain ``open(path, "wb")`` would give (0666 less the umask), not the temp
    file's private 0600: a private folder keeps it private, and a shared one shares it, as with any tool.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def npz_bytes(arrays: dict[str, np.ndarray], *, compress: bool = False) -> bytes:
    """``.npz`` bytes of ``arrays``, stored or (``compress``) deflated at :data:`COMPRESS_LEVEL`.

    Raises :class:`InvalidInputError` naming the array for object arrays, which would need pickle.
    """
    for name, arr in arrays.items():
        if np.asarray(arr).dtype.hasobject:
            raise InvalidInputError(
                name,
                "object arrays cannot be stored without pickle",
                allowed="numeric, bool or str arrays",
            )
    buf = io.BytesIO()
    if not compress:
        np.savez(buf, allow_pickle=False, **arrays)
        return buf.getvalue()
    # numpy's savez_compressed has no level; the same members (name.npy, zip64) written at a cheaper one.
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=COMPRESS_LEVEL) as archive:
        for name, arr in arrays.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(arr), allow_pickle=False)
    return buf.getvalue()


def write_pair(
    path: str | os.PathLike[str],
    arrays: dict[str, np.ndarray],
    manifest: Mapping[str, Any],
    *,
    compress: bool = False,
) -> tuple[Path, Path]:
    """Write ``base.npz`` (deflated when ``compress``) then ``base.json`` atomically; the manifest gains
    ``npz_file`` and ``npz_sha256``.

    The npz goes first so a reader that finds a manifest always finds the data it describes; a crash
    between the two leaves the old manifest, whose checksum then refuses the new npz.
    """
    npz_path, json_path = file_pair(path)
    data = npz_bytes(arrays, compress=compress)
    manifest = dict(manifest, npz_file=npz_path.name, npz_sha256=sha256_hex(data))
    text = json.dumps(manifest, indent=2, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(npz_path, data)
    atomic_write_bytes(json_path, text.encode("utf-8"))
    return npz_path, json_path


def read_pair(path: str | os.PathLike[str]) -> tuple[bytes, str]:
    """Raw ``(npz bytes, manifest text)`` of the pair at ``path``; missing files raise :class:`InvalidInputError`."""
    npz_path, json_path = file_pair(path)
    for field, p in (("manifest", json_path), ("npz", npz_path)):
        if not p.is_file():
            raise InvalidInputError(field, f"file {p} does not exist", allowed="an existing .npz + .json pair")
    return npz_path.read_bytes(), json_path.read_text(encoding="utf-8")


def parse_manifest(text: str | bytes, *, kind: str, versions: tuple[int, ...]) -> dict[str, Any]:
    """Parse a manifest and check its ``format`` and ``format_version``."""
    try:
        manifest = json.loads(text)
    except (ValueError, UnicodeDecodeError) as exc:
        raise InvalidInputError("manifest", f"is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict):
        raise InvalidInputError("manifest", "must be a JSON object")
    check_text("manifest", manifest)
    if manifest.get("format") != kind:
        raise InvalidInputError("manifest.format", f"{manifest.get('format')!r} is not {kind!r}", allowed=kind)
    version = manifest.get("format_version")
    if isinstance(version, bool) or version not in versions:
        raise InvalidInputError(
            "manifest.format_version", f"{version!r} is not supported", allowed=", ".join(map(str, versions))
        )
    return manifest


def check_text(field: str, value: object) -> None:
    """Refuse any string (keys included, at any depth) that cannot be encoded as UTF-8 (lone surrogates).

    JSON allows ``"\\ud800"`` escapes that decode to a lone surrogate, which no UTF-8 file, database
    driver or response can hold. Raises :class:`InvalidInputError` naming the path (``manifest.meta.x``).
    """
    stack: list[tuple[str, object]] = [(field, value)]
    while stack:
        where, item = stack.pop()
        if isinstance(item, dict):
            for key, child in item.items():
                stack.append((where, key))
                stack.append((f"{where}.{key}", child))
        elif isinstance(item, list):
            stack.extend((f"{where}[{i}]", child) for i, child in enumerate(item))
        elif isinstance(item, str):
            try:
                item.encode("utf-8")
            except UnicodeEncodeError:
                raise InvalidInputError(
                    where, "holds a lone surrogate (not encodable as UTF-8)", allowed="valid Unicode text"
                ) from None


def check_checksum(data: bytes, manifest: Mapping[str, Any]) -> None:
    """Refuse ``data`` unless its sha256 equals the manifest's ``npz_sha256``."""
    expected = manifest.get("npz_sha256")
    if not isinstance(expected, str):
        raise InvalidInputError("manifest.npz_sha256", "is missing", allowed="64 hex digits")
    actual = sha256_hex(data)
    if actual != expected.lower():
        raise InvalidInputError("npz", f"sha256 {actual} does not match the manifest's {expected}")


def read_npz(
    data: bytes,
    *,
    required: AbstractSet[str],
    optional: AbstractSet[str] = frozenset(),
    max_elements: int = 50_000_000,
    max_bytes: int = MAX_ARRAY_BYTES,
    max_str_chars: int = MAX_STR_CHARS,
    max_rows: int | None = None,
) -> dict[str, np.ndarray]:
    """Arrays of an uncompressed or deflated ``.npz`` without pickle, checking members before reading.

    Every member's header is checked before any member's data is read: at most ``max_elements`` elements
    per member, at most ``max_bytes`` bytes (item size × elements) over all members, text (``<U``)
    items of at most ``max_str_chars`` characters and, when ``max_rows`` is given, at most that many rows
    (the first axis) per member.

    Raises :class:`InvalidInputError` naming the entry for a bad archive, an unknown, missing, object
    or oversized member, or a truncated array; never lets ``MemoryError`` out.
    """
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        names = archive.namelist()
    except (zipfile.BadZipFile, ValueError, OSError) as exc:
        raise InvalidInputError("npz", f"is not a zip archive ({exc})") from None
    entries: dict[str, str] = {}
    for member in names:
        entry = member[:-4] if member.endswith(".npy") else member
        if entry not in required and entry not in optional:
            raise InvalidInputError(
                f"npz[{entry}]",
                "is not an expected entry",
                allowed=", ".join(sorted(required | optional)),
            )
        if entry in entries:
            raise InvalidInputError(f"npz[{entry}]", "appears twice")
        entries[entry] = member
    missing = sorted(required - entries.keys())
    if missing:
        raise InvalidInputError(f"npz[{missing[0]}]", "is missing")
    total_bytes = 0
    for entry, member in entries.items():
        total_bytes += _checked_header(archive, member, f"npz[{entry}]", max_elements, max_str_chars, max_rows)
        if total_bytes > max_bytes:
            raise InvalidInputError(
                f"npz[{entry}]", f"the arrays would take {total_bytes} bytes", allowed=f"<= {max_bytes} bytes in all"
            )
    arrays: dict[str, np.ndarray] = {}
    for entry, member in entries.items():
        try:
            with archive.open(member) as fh:
                arrays[entry] = np.lib.format.read_array(fh, allow_pickle=False)
        except MemoryError:
            raise InvalidInputError(
                f"npz[{entry}]", "does not fit in memory", allowed=f"<= {max_bytes} bytes"
            ) from None
        except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError, TypeError, RuntimeError) as exc:
            raise InvalidInputError(f"npz[{entry}]", f"cannot be read ({exc})") from None
    return arrays


def _checked_header(
    archive: zipfile.ZipFile, member: str, field: str, max_elements: int, max_str_chars: int, max_rows: int | None
) -> int:
    """Bytes the member's array would take, after refusing object dtypes and oversized shapes or items."""
    try:
        with archive.open(member) as fh:
            version = np.lib.format.read_magic(fh)
            if version not in _HEADER_READERS:
                raise InvalidInputError(field, f".npy format {version} is not supported", allowed="1.0, 2.0")
            shape, _fortran, dtype = _HEADER_READERS[version](fh)
    except InvalidInputError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError, TypeError, RuntimeError, MemoryError) as exc:
        raise InvalidInputError(field, f"cannot be read ({exc})") from None
    if dtype.hasobject:
        raise InvalidInputError(field, "holds Python objects (would need pickle)", allowed="numeric, bool or str")
    if dtype.kind == "U" and dtype.itemsize // 4 > max_str_chars:
        raise InvalidInputError(
            field, f"text items of {dtype.itemsize // 4} characters are too long", allowed=f"<= {max_str_chars}"
        )
    if max_rows is not None and shape and int(shape[0]) > max_rows:
        raise InvalidInputError(field, f"{int(shape[0])} rows is too many", allowed=f"<= {max_rows} rows")
    # Python ints: a hostile shape cannot overflow the product.
    n_elements = 1
    for dim in shape:
        n_elements *= int(dim)
    if n_elements > max_elements:
        raise InvalidInputError(field, f"shape {shape} is too large", allowed=f"<= {max_elements} elements")
    return n_elements * int(dtype.itemsize)

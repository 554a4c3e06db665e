"""An append-only log of finished work (one JSON object a line), so an interrupted run resumes where it stopped.

Each entry is a JSON object with a ``"key"``: a digest of everything that determines the work
(:func:`task_key`), never a name or a position alone, so a log left behind by a run with other inputs is
simply not matched. Every append is flushed and fsync'ed before the caller goes on; an interrupt can only tear
the last line, which :meth:`TaskLog.entries` ignores. Floats round-trip exactly (``json`` writes ``repr``);
numpy arrays and scalars are written as lists and numbers, and read back as such.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _canonical(value: Any) -> Any:
    """``value`` as plain JSON data; bytes stand in as their SHA-256 (a model file's content, not its size)."""
    if isinstance(value, bytes | bytearray):
        return {"sha256": hashlib.sha256(value).hexdigest()}
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    return value


def _plain(value: Any) -> Any:
    """``json.dumps`` ``default``: numpy arrays as (nested) lists, numpy scalars as Python numbers."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON data")


def task_key(fn: Callable[..., Any], task: Mapping[str, Any]) -> str:
    """Digest (hex, 24 chars) of the function's qualified name and its keyword arguments ``task``.

    Raises TypeError for an argument JSON cannot write (the task is then not plain data).
    """
    name = f"{fn.__module__}.{fn.__qualname__}"
    text = json.dumps([name, _canonical(task)], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:24]


class TaskLog:
    """Entries by key in the JSON-lines file ``path`` (created with its folder on the first append)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    def entries(self) -> dict[str, dict[str, Any]]:
        """Every complete entry by key (the last one wins); a torn or foreign line is skipped."""
        if not self.path.exists():
            return {}
        found: dict[str, dict[str, Any]] = {}
        for text in self.path.read_text(encoding="utf-8").splitlines():
            try:
                entry = json.loads(text)
            except json.JSONDecodeError:
                continue
            if isinstance(entry, dict) and isinstance(entry.get("key"), str):
                found[entry["key"]] = entry
        return found

    def load(self, keys: Sequence[str]) -> dict[str, Any]:
        """The ``"result"`` of each of ``keys`` that has an entry (the ``ResultStore`` of ``run_tasks``)."""
        entries = self.entries()
        return {key: entries[key]["result"] for key in keys if key in entries and "result" in entries[key]}

    def save(self, key: str, result: Any) -> None:
        """Append the entry ``{"key": key, "result": result}`` (``result`` must be JSON data)."""
        self.append({"key": key, "result": result})

    def append(self, entry: Mapping[str, Any]) -> None:
        """Write ``entry`` (a JSON object with a string ``"key"``) durably at the end of the log."""
        if not isinstance(entry.get("key"), str):
            raise ValueError("a log entry needs a string 'key'")
        line = json.dumps(entry, separators=(",", ":"), default=_plain) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a", encoding="utf-8") as f:
            if f.tell() > 0 and not self._ends_with_newline():
                f.write("\n")  # after a torn line, start a fresh one rather than extend the torn one
            f.write(line)
            f.flush()
            os.fsync(f.fileno())

    def _ends_with_newline(self) -> bool:
        with self.path.open("rb") as f:
            f.seek(-1, os.SEEK_END)
            return f.read(1) == b"\n"

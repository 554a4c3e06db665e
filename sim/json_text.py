"""JSON text from users (line types, conditions), parsed with an error that says where and why it is malformed.

Beyond :func:`json.loads` the reader refuses a key that appears twice in one object (``json`` keeps the last
one silently, so a typo'd copy of a field would win unnoticed) and accepts one leading UTF-8 byte-order mark:
Windows editors write it, it carries no content, and refusing it would only make the user re-save the file.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from sim.errors import InvalidParameterError

_BOM = "\ufeff"


class _DuplicateKey(Exception):
    """Raised inside the decoder; turned into :class:`InvalidParameterError` by :func:`parse_json`."""

    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook``: the object as a dict, refusing a key that appears twice."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def parse_json(text: str, *, source: str | None = None) -> Any:
    """``json.loads(text)`` for user files; every way the text can be unusable raises one clear error.

    Args:
        text: the JSON text (one leading UTF-8 BOM is ignored).
        source: what the text came from (a file path), named in the error; None says "JSON".

    Raises:
        InvalidParameterError: ``field`` = the duplicated key, or ``"json"`` for malformed text (with line and
            column), an integer literal longer than Python's conversion limit (4300 digits), or nesting too
            deep to decode (the interpreter's recursion limit, about 1000 levels).
    """
    where = f"{source}: " if source else ""
    if text.startswith(_BOM):
        text = text[len(_BOM) :]
    try:
        return json.loads(text, object_pairs_hook=_unique_pairs)
    except _DuplicateKey as exc:
        raise InvalidParameterError(
            exc.key,
            f"appears more than once in one JSON object{f' of {source}' if source else ''}",
            allowed="each key once",
        ) from None
    except json.JSONDecodeError as exc:
        raise InvalidParameterError(
            "json", f"{where}malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise InvalidParameterError(
            "json", f"{where}nested too deeply to read", allowed="a flat JSON object (nesting below ~1000 levels)"
        ) from None
    except ValueError as exc:  # an integer literal beyond sys.get_int_max_str_digits()
        raise InvalidParameterError(
            "json",
            f"{where}a number cannot be read: {str(exc).split(';')[0]}",  # drop Python's set_int_max_str_digits tip
            allowed=f"numbers of at most {sys.get_int_max_str_digits()} digits",
        ) from None

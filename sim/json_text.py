"""JSON text from users (line types, conditions), parsed with an error that says where it is malformed."""

from __future__ import annotations

import json
from typing import Any

from sim.errors import InvalidParameterError


def parse_json(text: str) -> Any:
    """``json.loads(text)``; malformed text raises :class:`InvalidParameterError` naming line and column."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidParameterError(
            "json", f"malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None

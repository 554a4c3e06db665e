"""Schemas shared by every resource: errors, paginated lists, and the text rules of every request body.

Text rules, checked before any route runs (so a refused request stores nothing):

- every string at any depth of a body (dict keys included) is valid Unicode (no lone surrogates, which
  no UTF-8 file, database driver or response can hold) and at most :data:`MAX_TEXT_CHARS` characters;
- names (:data:`Name`, :data:`SegmentName`) are 1..N printable characters, not only blanks;
  :data:`SegmentName` (used as it is in URLs such as ``/api/line-types/{name}``) also has no ``/``
  and is not only dots (``.`` and ``..`` are path steps, not names);
- a *new* name (:data:`NewName`, :data:`NewSegmentName`: what a client creates, not what it refers to)
  has no surrounding blanks and cannot be a look-alike of another name: a display name must be in
  Unicode NFKC form (``"Ａ"`` is the fullwidth twin of ``"A"``); a line-type name is ASCII letters,
  digits, ``-``, ``_`` and ``.``, starting with a letter or digit (see :data:`SEGMENT_NAME_PATTERN`).

Types are strict (:class:`StrictModel`): ``true`` or ``"0.5"`` is not a number, ``1`` is not a boolean,
``1.0`` is not an integer id or condition, and NaN/Infinity are not numbers at all; JSON integers are
still accepted where a float is expected.
"""

from __future__ import annotations

import re
import unicodedata
from typing import Annotated, Any, Generic, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from server.workflows.seeds import MAX_SEED

T = TypeVar("T")

#: Longest string anywhere in a request body, characters (names are shorter: see the name types).
MAX_TEXT_CHARS = 10_000
#: Longest stored name (datasets, models, sweeps, jobs), characters; the database column's length.
MAX_NAME_CHARS = 128
#: Longest line-type name, characters (``sim.line_type.MAX_NAME_LENGTH``; the database column's length).
MAX_SEGMENT_NAME_CHARS = 64
#: A new line-type name. RFC 3986's unreserved characters minus ``~``, so the name is the same string
#: in a URL path or query (no percent-encoding, no ``+``/space ambiguity), a file name on every OS, a
#: shell word and a CSV cell (the first character is never ``=``, ``+``, ``-`` or ``@``, which
#: spreadsheets read as a formula, nor ``.``, so ``.``/``..`` cannot occur); ASCII only, so no two
#: names look alike through Unicode compatibility forms. Every built-in name (``OC-60sq``) fits.
SEGMENT_NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
SEGMENT_NAME_RULE = f"1..{MAX_SEGMENT_NAME_CHARS} characters of A-Z a-z 0-9 - _ . starting with a letter or digit"


def _text_error(where: str, message: str, allowed: str) -> PydanticCustomError:
    return PydanticCustomError("text", "{where}: " + message, {"where": where, "allowed": allowed})


def check_body_text(value: Any) -> None:
    """Raise a pydantic ``text`` error for the first string in ``value`` (any depth) that breaks the rules.

    ``value`` is a body's raw object; its own fields' strings are bounded by their declared lengths (a
    base64 upload is long), strings nested deeper (free-form JSON such as a manifest) by
    :data:`MAX_TEXT_CHARS`.
    """
    stack: list[tuple[str, Any, int]] = [("", value, 0)]
    while stack:
        at, item, depth = stack.pop()
        if isinstance(item, dict):
            for key, child in item.items():
                stack.append((at, key, depth + 2))
                stack.append((f"{at}.{key}" if at else str(key), child, depth + 1))
        elif isinstance(item, (list, tuple)):
            stack.extend((f"{at}[{i}]", child, depth + 1) for i, child in enumerate(item))
        elif isinstance(item, str):
            if depth >= 2 and len(item) > MAX_TEXT_CHARS:
                raise _text_error(at or "body", "text is too long", f"<= {MAX_TEXT_CHARS} characters")
            try:
                item.encode("utf-8")
            except UnicodeEncodeError:
                raise _text_error(at or "body", "holds a lone surrogate", "valid Unicode text") from None


def _name(max_chars: int, *, segment: bool) -> Any:
    rule = f"1..{max_chars} printable characters, not only blanks" + (", no '/', not only dots" if segment else "")

    def check(value: str) -> str:
        if not value.strip() or len(value) > max_chars or not value.isprintable():
            raise PydanticCustomError("name", "is not a usable name", {"allowed": rule})
        if segment and ("/" in value or not value.strip(".")):
            raise PydanticCustomError("name", "cannot be used as a URL path segment", {"allowed": rule})
        return value

    return AfterValidator(check)


def _new_name(rule: str, *, segment: bool) -> Any:
    def check(value: str) -> str:
        if value != value.strip():
            raise PydanticCustomError("name", "has leading or trailing blanks", {"allowed": rule})
        if segment and not SEGMENT_NAME_PATTERN.fullmatch(value):
            raise PydanticCustomError("name", "holds a character line-type names do not allow", {"allowed": rule})
        normal = unicodedata.normalize("NFKC", value)
        if normal != value:
            raise PydanticCustomError(
                "name", "is not in Unicode NFKC form (write '{normal}')", {"normal": normal, "allowed": rule}
            )
        return value

    return AfterValidator(check)


#: A display name (dataset, model, sweep, job) as a request refers to or stores it.
Name = Annotated[str, Field(min_length=1, max_length=MAX_NAME_CHARS), _name(MAX_NAME_CHARS, segment=False)]
#: A name that is also a URL path segment (line types), as a request refers to it (a stored line type
#: created before the stricter :data:`NewSegmentName` rule stays reachable).
SegmentName = Annotated[
    str, Field(min_length=1, max_length=MAX_SEGMENT_NAME_CHARS), _name(MAX_SEGMENT_NAME_CHARS, segment=True)
]
#: A display name a request creates: also no surrounding blanks and in NFKC form.
NewName = Annotated[
    Name,
    _new_name(f"1..{MAX_NAME_CHARS} printable characters in Unicode NFKC form, no surrounding blanks", segment=False),
]
#: A line-type name a request creates: :data:`SEGMENT_NAME_PATTERN`.
NewSegmentName = Annotated[SegmentName, _new_name(SEGMENT_NAME_RULE, segment=True)]
#: A stored id (``/api/<things>/{id}``).
Id = Annotated[str, Field(min_length=1, max_length=64)]


class ErrorPublic(BaseModel):
    """Every 4xx body: what is wrong, with which field, and what would be accepted."""

    error: str = Field(description="not_found | conflict | invalid | unauthorized | too_large")
    message: str
    field: str | None = None
    allowed: str | None = None
    errors: list[dict[str, Any]] = Field(default_factory=list, description="all validation problems")


class PagePublic(BaseModel, Generic[T]):
    """One page of a list."""

    items: list[T]
    total: int = Field(ge=0, description="matching items overall")
    limit: int
    offset: int


class StrictModel(BaseModel):
    """Request bodies: unknown keys are errors (a typo must not be silently ignored), every string at
    any depth follows the text rules of this module, and types are not coerced.

    ``strict`` because a lax ``true`` → 1.0 or ``"3"`` → 3 hides a client bug behind a run that looks
    right (JSON integers still fill float fields); ``allow_inf_nan=False`` so NaN, ``Infinity`` and
    ``1e400`` (which Python's JSON parser reads as inf) are reported as not finite, not as out of range.
    """

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _valid_text(cls, data: Any) -> Any:
        check_body_text(data)
        return data


class ORMModel(BaseModel):
    model_config = ConfigDict(from_attributes=True)


#: Seeds are stored as 32-bit integers.
SeedField = Field(0, ge=0, le=MAX_SEED, description="random seed (reproducible runs)")

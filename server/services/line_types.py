"""Line types: the built-in catalog (read-only) plus custom types stored in the database.

Names are unique across both; a custom type cannot shadow a built-in. Validation is
:class:`sim.line_type.LineType`'s, so the API reports the same field names and ranges as the CLI.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.db.models import LineTypeRow
from server.errors import Conflict, Invalid, NotFound
from server.services.common import Page, ServiceContext, check_page, domain_errors
from sim.catalog import builtin_lines
from sim.line_type import LineType


@dataclass(frozen=True)
class LineTypeView:
    """A line type with where it comes from (``builtin`` True for the catalog)."""

    line: LineType
    builtin: bool

    @property
    def name(self) -> str:
        return self.line.name


class LineTypeService:
    """List, read, create, update and delete line types."""

    def __init__(self, service_context: ServiceContext) -> None:
        self._context = service_context

    def list(self, *, limit: int = 100, offset: int = 0, builtin: bool | None = None) -> Page[LineTypeView]:
        """Built-ins first (catalog order), then custom types by name."""
        check_page(limit, offset)
        views: list[LineTypeView] = []
        if builtin in (None, True):
            views += [LineTypeView(line, True) for line in builtin_lines().values()]
        if builtin in (None, False):
            with self._context.db.read() as session:
                rows = session.scalars(select(LineTypeRow).order_by(LineTypeRow.name)).all()
                views += [LineTypeView(row.to_line_type(), False) for row in rows]
        return Page(views[offset : offset + limit], len(views), limit, offset)

    def get(self, name: str) -> LineTypeView:
        catalog = builtin_lines()
        if name in catalog:
            return LineTypeView(catalog[name], True)
        with self._context.db.read() as session:
            row = session.scalar(select(LineTypeRow).where(LineTypeRow.name == name))
            if row is None:
                raise NotFound(f"no line type named {name!r}", field="name")
            return LineTypeView(row.to_line_type(), False)

    def resolve(self, spec: str | Mapping[str, Any], *, field: str = "line") -> LineType:
        """A line type from a name (built-in or custom) or a full LineType mapping (validated)."""
        if isinstance(spec, str):
            try:
                return self.get(spec).line
            except NotFound:
                raise Invalid(
                    f"no line type named {spec!r}",
                    field=field,
                    allowed="a built-in or custom line-type name, or a LineType object",
                ) from None
        if isinstance(spec, Mapping):
            with domain_errors(field):
                return LineType.from_dict(spec)
        raise Invalid(f"must be a name or an object, got {type(spec).__name__}", field=field)

    def create(self, data: Mapping[str, Any]) -> LineTypeView:
        with domain_errors():
            line = LineType.from_dict(data)
        if line.name in builtin_lines():
            raise Conflict(
                f"{line.name!r} is a built-in line type", field="name", allowed="a name not in the built-in catalog"
            )
        with self._context.db.write() as session:
            if session.scalar(select(func.count()).where(LineTypeRow.name == line.name)):
                raise Conflict(f"a line type named {line.name!r} exists", field="name", allowed="a new name")
            row = LineTypeRow()
            row.assign(line)
            session.add(row)
        return LineTypeView(line, False)

    def update(self, name: str, changes: Mapping[str, Any]) -> LineTypeView:
        """Change fields of a custom line type (a rename keeps names unique)."""
        with self._context.db.write() as session:
            row = _custom_row(session, name)
            merged = dict(row.to_line_type().to_dict(), **dict(changes))
            with domain_errors():
                line = LineType.from_dict(merged)
            if line.name != name:
                taken = line.name in builtin_lines() or session.scalar(
                    select(func.count()).where(LineTypeRow.name == line.name)
                )
                if taken:
                    raise Conflict(f"a line type named {line.name!r} exists", field="name", allowed="a new name")
            row.assign(line)
        return LineTypeView(line, False)

    def delete(self, name: str) -> None:
        with self._context.db.write() as session:
            row = _custom_row(session, name)
            session.delete(row)


def _custom_row(session: Session, name: str) -> LineTypeRow:
    """The stored custom line type ``name``; a built-in name is a :class:`Conflict` (read-only)."""
    if name in builtin_lines():
        raise Conflict(f"{name!r} is a built-in line type and read-only", field="name", allowed="custom line types")
    row = session.scalar(select(LineTypeRow).where(LineTypeRow.name == name))
    if row is None:
        raise NotFound(f"no custom line type named {name!r}", field="name")
    return row

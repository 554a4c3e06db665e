"""Line types: the built-in catalog (read-only) plus custom types stored in the database.

Names are unique across both; a custom type cannot shadow a built-in. Validation is
:class:`sim.line_type.LineType`'s plus :func:`sim.buildability.check_buildable` (the arms must reach the
line's start pose), so the API reports the same field names and ranges as the CLI, at create time rather
than inside a job.

A name is a line type's identity in the provenance: recordings, runs and the datasets built from them store
the name and a snapshot of the parameters. So a line type that stored recordings or runs (or an active job)
use can be neither deleted nor changed (:class:`Conflict` naming what uses it), and a name they use cannot
be given other parameters, by a create or by an inline line type; otherwise one name would stand for two
physically different lines, and a dataset's ``meta.line`` and ``meta.lines`` could disagree.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, fields
from typing import Any

from sqlalchemy import func, select, text
from sqlalchemy.orm import Session

from server.db.models import Job, LineTypeRow, Recording, Run
from server.errors import Conflict, Invalid, NotFound
from server.services.common import Page, ServiceContext, check_page, domain_errors, name_key
from server.services.deletion import ACTIVE_JOB_STATES, refuse_if_in_use
from sim.buildability import check_buildable
from sim.catalog import builtin_lines
from sim.line_type import LineType


def buildable_line(data: Mapping[str, Any]) -> LineType:
    """A :class:`LineType` from ``data`` that the cell can also be built for (see :mod:`sim.buildability`).

    Raises the core's :class:`~sim.errors.InvalidParameterError` naming the field and the range that works.
    """
    line = LineType.from_dict(data)
    check_buildable(line)
    return line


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
                line = buildable_line(spec)
            self._refuse_other_parameters(line, field=f"{field}.name")
            return line
        raise Invalid(f"must be a name or an object, got {type(spec).__name__}", field=field)

    def create(self, data: Mapping[str, Any]) -> LineTypeView:
        with domain_errors():
            line = buildable_line(data)
        if line.name in builtin_lines():
            raise Conflict(
                f"{line.name!r} is a built-in line type", field="name", allowed="a name not in the built-in catalog"
            )
        with self._context.db.write() as session:
            if session.scalar(select(func.count()).where(LineTypeRow.name == line.name)):
                raise Conflict(f"a line type named {line.name!r} exists", field="name", allowed="a new name")
            _refuse_look_alike(session, line.name)
            refuse_other_parameters_in(session, [line], field="name")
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
                line = buildable_line(merged)
            if line == row.to_line_type():
                return LineTypeView(line, False)  # nothing changes: nothing to refuse
            _refuse_if_used(session, name, "changed")
            if line.name != name:
                taken = line.name in builtin_lines() or session.scalar(
                    select(func.count()).where(LineTypeRow.name == line.name)
                )
                if taken:
                    raise Conflict(f"a line type named {line.name!r} exists", field="name", allowed="a new name")
                _refuse_look_alike(session, line.name, renaming=name)
                refuse_other_parameters_in(session, [line], field="name")
            row.assign(line)
        return LineTypeView(line, False)

    def delete(self, name: str) -> None:
        with self._context.db.write() as session:
            row = _custom_row(session, name)
            _refuse_if_used(session, name, "deleted")
            session.delete(row)

    def _refuse_other_parameters(self, line: LineType, *, field: str) -> None:
        """:func:`refuse_other_parameters_in` at request time (an inline line type may repeat a stored one
        exactly, never shadow it); the transaction that stores the new user checks again."""
        with self._context.db.read() as session:
            refuse_other_parameters_in(session, [line], field=field)


#: How many users of a line type a conflict message lists by id.
LISTED_USERS = 3


def _users(session: Session, entity: type[Recording] | type[Run], name: str) -> tuple[int, list[str]]:
    where = entity.line_name == name
    total = int(session.scalar(select(func.count()).select_from(entity).where(where)) or 0)
    ids = list(session.scalars(select(entity.id).where(where).order_by(entity.id).limit(LISTED_USERS)))
    return total, ids


def _refuse_if_used(session: Session, name: str, action: str) -> None:
    """:class:`Conflict` naming ``name`` when stored recordings or runs, or an active job, use line type ``name``."""
    parts = []
    for entity, what in ((Recording, "recording"), (Run, "run")):
        total, ids = _users(session, entity, name)
        if total:
            more = f" and {total - len(ids)} more" if total > len(ids) else ""
            parts.append(f"{total} {what}(s) ({', '.join(ids)}{more})")
    if parts:
        raise Conflict(
            f"line type {name!r} cannot be {action}: {' and '.join(parts)} were made with it",
            field="name",
            allowed="a line type no stored recording or run uses (delete those first, or create a new line type)",
        )
    refuse_if_in_use(session, name, field="name")


def _refuse_recorded_with_other_parameters(session: Session, line: LineType, *, field: str) -> None:
    """:class:`Conflict` naming ``field`` when a stored recording or run names ``line.name`` with other
    parameters (e.g. made with an inline line type, or before the line type was deleted)."""
    params = line.to_dict()
    for entity, what in ((Recording, "recording"), (Run, "run")):
        for row_id, recorded in session.execute(
            select(entity.id, entity.line_params).where(entity.line_name == line.name)
        ):
            if recorded != params:
                raise Conflict(
                    f"{what} {row_id} was made with a line {line.name!r} of other parameters",
                    field=field,
                    allowed=f"the parameters {what} {row_id} records, or a new name",
                )


#: A mapping in a job's parameters with exactly these keys is a line type (given inline or resolved).
_LINE_FIELDS = frozenset(f.name for f in fields(LineType))


def _lines_in(value: Any) -> Iterator[Mapping[str, Any]]:
    """Every line-type mapping anywhere in the JSON value ``value`` (job parameters)."""
    if isinstance(value, Mapping):
        if set(value) == _LINE_FIELDS:
            yield value
            return
        for item in value.values():
            yield from _lines_in(item)
    elif isinstance(value, list | tuple):
        for item in value:
            yield from _lines_in(item)


def refuse_other_parameters_in(session: Session, lines: Iterable[LineType], *, field: str) -> None:
    """:class:`Conflict` naming ``field`` when a stored line type, recording or run, or a queued or running
    job, has one of ``lines``' names with other parameters.

    Run it inside the write transaction that stores a new user of the lines (a job, a take, a run): two
    clients that send one new name with two sets of parameters at the same moment then cannot both be
    accepted. SQLite write transactions are serial already; on PostgreSQL each name is locked for the
    rest of the transaction (an advisory lock), so the second one waits and then sees the first.
    """
    lines = list(lines)
    if session.get_bind().dialect.name == "postgresql":
        for name in sorted({line.name for line in lines}):
            session.execute(text("SELECT pg_advisory_xact_lock(hashtext(:key))"), {"key": f"liveline.line:{name}"})
    catalog = builtin_lines()
    for line in lines:
        params = line.to_dict()
        row = session.scalar(select(LineTypeRow).where(LineTypeRow.name == line.name))
        stored = catalog.get(line.name) or (row.to_line_type() if row is not None else None)
        if stored is not None and stored != line:
            raise Conflict(
                f"{line.name!r} is a stored line type with other parameters",
                field=field,
                allowed=f"the parameters of {line.name!r}, or a new name",
            )
        _refuse_recorded_with_other_parameters(session, line, field=field)
        for job in session.scalars(select(Job).where(Job.state.in_(ACTIVE_JOB_STATES))):
            if any(other.get("name") == line.name and other != params for other in _lines_in(job.params)):
                raise Conflict(
                    f"job {job.id} ({job.kind}, {job.state}) uses a line {line.name!r} of other parameters",
                    field=field,
                    allowed=f"the parameters job {job.id} uses, or a new name",
                )


def _custom_row(session: Session, name: str) -> LineTypeRow:
    """The stored custom line type ``name``; a built-in name is a :class:`Conflict` (read-only)."""
    if name in builtin_lines():
        raise Conflict(f"{name!r} is a built-in line type and read-only", field="name", allowed="custom line types")
    row = session.scalar(select(LineTypeRow).where(LineTypeRow.name == name))
    if row is None:
        raise NotFound(f"no custom line type named {name!r}", field="name")
    return row


def _refuse_look_alike(session: Session, name: str, *, renaming: str | None = None) -> None:
    """Refuse ``name`` when a built-in or another stored line type differs from it only by case, blanks or
    Unicode compatibility forms (:func:`server.services.common.name_key`): a person could not tell them apart
    in a list. ``renaming``: the stored name being renamed, which may look like its new name."""
    key = name_key(name)
    for other in [*builtin_lines(), *session.scalars(select(LineTypeRow.name))]:
        if other not in (name, renaming) and name_key(other) == key:
            raise Conflict(
                f"{name!r} looks the same as the line type {other!r}",
                field="name",
                allowed="a name that differs in more than case, blanks or character forms",
            )

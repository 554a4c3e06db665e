"""``liveline lines``: list the built-in line catalog, check a line-type JSON file."""

from __future__ import annotations

import argparse
import json
import sys

from sim.catalog import builtin_lines
from sim.line_type import LineType

_COLUMNS = (
    ("name", "name", "{}"),
    ("outer_diameter_mm", "OD mm", "{:.1f}"),
    ("bending_stiffness_Nm2", "EI N·m²", "{:.3g}"),
    ("linear_density_kg_m", "kg/m", "{:.3f}"),
    ("friction", "μ", "{:.2f}"),
    ("clearance_mm", "clear. mm", "{:.1f}"),
    ("sleeve_length_mm", "sleeve mm", "{:.0f}"),
)


def format_table(lines: list[LineType]) -> str:
    rows = [[fmt.format(getattr(line, key)) for key, _, fmt in _COLUMNS] for line in lines]
    headers = [title for _, title, _ in _COLUMNS]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    out = ["  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))]
    out += [
        "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))) for r in rows
    ]
    return "\n".join(out)


def _list(args: argparse.Namespace) -> int:
    lines = list(builtin_lines().values())
    if args.json:
        print(json.dumps([line.to_dict() for line in lines], indent=2))
    else:
        print(format_table(lines))
    return 0


def _check(args: argparse.Namespace) -> int:
    """Validate one line-type file; its errors print as ``liveline lines check: error: …`` (exit 2)."""
    # Imported here, not at the top: it loads MuJoCo, which every other command's --help would pay for.
    from sim.buildability import check_buildable
    from sim.errors import SimError

    try:
        line = LineType.from_file(args.file)
        check_buildable(line)  # the same rule as the API's create: the arms must reach the start pose
    except SimError as exc:  # caught here, not in main(): main's prefix names only the group ("lines")
        print(f"liveline lines check: error: {exc}", file=sys.stderr)
        return 2
    print(f"ok: {args.file} is a valid line type")
    print(format_table([line]))
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "lines",
        help="list built-in line types, check a line-type JSON file",
        description="Line types: the electric line and its sleeve.",
    )
    lines_sub = parser.add_subparsers(dest="lines_command", metavar="ACTION")
    lines_sub.required = True
    p_list = lines_sub.add_parser(
        "list",
        help="list the built-in catalog (A, B and 16 conductor kinds)",
        description="List the built-in line catalog.",
    )
    p_list.add_argument("--json", action="store_true", help="print JSON (exactly the LineType keys)")
    p_list.set_defaults(func=_list)
    p_check = lines_sub.add_parser(
        "check",
        help="validate a line-type JSON file",
        description="Validate a line-type JSON file; non-zero exit with the offending field on error.",
    )
    p_check.add_argument("file", help="path to a JSON object with exactly the LineType keys")
    p_check.set_defaults(func=_check)

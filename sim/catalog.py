"""The built-in line catalog: the paper's Type A and Type B, and 16 live-line conductor kinds.

The catalog ships as ``sim/data/lines.json``. Type A (18 mm) and Type B (14 mm) are the two lines of the
paper (1 mm clearance each); B is thinner and much less stiff, so its contact forces are clearly smaller.
The other 16 are covered (OC/OE) and bare (ACSR/HAL) distribution conductors with bending stiffness
growing roughly with d^4. Values are representative, not a manufacturer's data sheet.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

from sim.errors import InvalidParameterError
from sim.line_type import LineType


@lru_cache(maxsize=1)
def builtin_lines() -> dict[str, LineType]:
    """All built-in line types by name, in catalog order (A and B first)."""
    text = resources.files("sim").joinpath("data/lines.json").read_text(encoding="utf-8")
    lines = [LineType.from_dict(entry) for entry in json.loads(text)]
    return {line.name: line for line in lines}


def get_line(spec: str | Path) -> LineType:
    """A built-in line by name (``"A"``, ``"B"``, ``"OC-60sq"``…) or a line-type JSON file by path.

    Used by the CLI only: the API never turns client input into a path.
    """
    catalog = builtin_lines()
    if isinstance(spec, str) and spec in catalog:
        return catalog[spec]
    path = Path(spec)
    if path.suffix.lower() == ".json" and path.exists():
        return LineType.from_file(path)
    raise InvalidParameterError(
        "line", f"{str(spec)!r} is neither a built-in line nor a JSON file", allowed=", ".join(catalog)
    )

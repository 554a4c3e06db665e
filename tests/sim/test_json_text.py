"""User JSON is parsed with errors that point at the broken spot; both JSON readers of ``sim`` use it."""

from __future__ import annotations

import pytest

from sim.conditions import InitialCondition
from sim.errors import InvalidParameterError
from sim.json_text import parse_json
from sim.line_type import LineType


def test_valid_text_parses():
    assert parse_json('{"x_offset_mm": 1.5}') == {"x_offset_mm": 1.5}


@pytest.mark.parametrize("reader", [parse_json, InitialCondition.from_json, LineType.from_json])
def test_malformed_text_names_line_and_column(reader):
    with pytest.raises(InvalidParameterError) as info:
        reader('{\n  "x_offset_mm": 1.5,\n}')
    message = str(info.value)
    assert "json" in message and "malformed JSON at line 3 column 1" in message

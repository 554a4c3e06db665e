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


def test_a_duplicate_key_is_refused_naming_the_key_and_the_file(tmp_path):
    with pytest.raises(InvalidParameterError) as info:
        parse_json('{"a": 1, "b": {"c": 1, "c": 2}}', source="f.json")
    assert info.value.field == "c" and "more than once" in str(info.value) and "f.json" in str(info.value)
    path = tmp_path / "dup.json"
    path.write_text(_line_text()[:-1] + ', "name": "Y"}', encoding="utf-8")
    with pytest.raises(InvalidParameterError) as info:
        LineType.from_file(path)
    assert info.value.field == "name" and str(path) in str(info.value)


def test_a_utf8_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + _line_text().encode())
    assert LineType.from_file(path).name == "X"
    assert parse_json('\ufeff{"x_offset_mm": 1}') == {"x_offset_mm": 1}


@pytest.mark.parametrize(
    ("text", "words"),
    [("[" * 100_000 + "]" * 100_000, "nested too deeply"), ('{"a": ' + "9" * 5001 + "}", "number cannot be read")],
)
def test_what_the_decoder_raises_beyond_syntax_is_a_parameter_error_naming_the_file(tmp_path, text, words):
    path = tmp_path / "odd.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InvalidParameterError) as info:
        LineType.from_file(path)
    assert info.value.field == "json" and words in str(info.value) and str(path) in str(info.value)
    assert "set_int_max_str_digits" not in str(info.value)


def _line_text() -> str:
    return (
        '{"name": "X", "outer_diameter_mm": 18.0, "bending_stiffness_Nm2": 12.0, "linear_density_kg_m": 0.75, '
        '"friction": 0.3, "clearance_mm": 1.0, "sleeve_length_mm": 80.0}'
    )

"""``liveline lines list/check`` as a user runs them."""

from __future__ import annotations

import json

import pytest

from server.cli import main


def test_lines_list_table_and_json(capsys):
    assert main(["lines", "list"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("name") and "OC-60sq" in out
    assert main(["lines", "list", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["name"] for d in data[:2]] == ["A", "B"] and len(data) == 18


def test_lines_check_good_and_bad(tmp_path, capsys):
    good = tmp_path / "good.json"
    good.write_text(
        json.dumps(
            dict(
                name="G",
                outer_diameter_mm=12,
                bending_stiffness_Nm2=3,
                linear_density_kg_m=0.4,
                friction=0.3,
                clearance_mm=1,
                sleeve_length_mm=60,
            )
        )
    )
    assert main(["lines", "check", str(good)]) == 0
    assert "valid line type" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text(good.read_text().replace('"friction": 0.3', '"friction": -1'))
    assert main(["lines", "check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "friction" in err and "allowed" in err


def test_lines_check_refuses_a_line_the_cell_cannot_build(tmp_path, capsys):
    bad = tmp_path / "soft.json"
    bad.write_text(
        json.dumps(
            {
                "name": "soft",
                "outer_diameter_mm": 18.0,
                "bending_stiffness_Nm2": 0.05,
                "linear_density_kg_m": 0.75,
                "friction": 0.3,
                "clearance_mm": 1.0,
                "sleeve_length_mm": 400.0,
            }
        )
    )
    assert main(["lines", "check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "sleeve_length_mm" in err and "bending_stiffness_Nm2 >=" in err and "ok:" not in err


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('{"name": "X", "name": "Y"}', "name: appears more than once"),
        ('{"name": ' + "9" * 5001 + "}", "number cannot be read"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ],
)
def test_lines_check_errors_name_the_action_and_the_file(tmp_path, capsys, text, words):
    path = tmp_path / "odd.json"
    path.write_text(text, encoding="utf-8")
    assert main(["lines", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("liveline lines check: error:") and words in err and str(path) in err
    assert len(err.strip().splitlines()) == 1

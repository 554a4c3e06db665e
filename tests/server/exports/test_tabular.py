"""CSV export: text cells a spreadsheet would run as formulas are neutralised; numbers stay numbers."""

from __future__ import annotations

import csv
import io

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from learning.dataset import Dataset
from server.exports import build, export_bytes
from server.exports.tabular import neutralise_formulas

HOSTILE = ['=HYPERLINK("http://evil.example","x")', "@SUM(1+1)", "+1+2", "-2+3", "\tcmd", "\rcmd"]


def _dataset(line: str, recording: str) -> Dataset:
    y = np.arange(1, 19)
    X = np.full((18, 5), -1.5)  # negative numbers: must stay numbers
    return Dataset.from_arrays(X, y, line=line, recording=recording, case=y, meta={"name": "hostile"})


def _csv_rows(dataset: Dataset) -> list[dict[str, str]]:
    data = export_bytes(build(dataset, "frames", {}, dataset_id="ds_test"), "csv", stem="ds_test")
    return list(csv.DictReader(io.StringIO(data.decode("utf-8"), newline="")))


@pytest.mark.parametrize("text", HOSTILE)
def test_formula_cells_are_prefixed_with_a_quote(text):
    rows = _csv_rows(_dataset(line=text, recording=text))
    assert {row["line"] for row in rows} == {"'" + text}
    assert {row["recording"] for row in rows} == {"'" + text}


def test_numbers_and_plain_text_are_left_alone():
    rows = _csv_rows(_dataset(line="A", recording="rec_1"))
    assert {row["line"] for row in rows} == {"A"} and {row["recording"] for row in rows} == {"rec_1"}
    assert {row["Fx_N"] for row in rows} == {"-1.5"}
    assert {row["source"] for row in rows} == {"measured"}


def test_parquet_keeps_the_text_as_given(tmp_path):
    text = HOSTILE[0]
    data = export_bytes(build(_dataset(line=text, recording="r"), "frames", {}, dataset_id="ds"), "parquet", stem="d")
    table = pq.read_table(io.BytesIO(data))
    assert set(table.column("line").to_pylist()) == {text}


def test_neutralise_formulas_keeps_nulls_and_types():
    table = pa.table({"t": pa.array(["=1", None, "ok"]), "x": pa.array([-1.0, 2.0, 3.0])})
    out = neutralise_formulas(table)
    assert out.column("t").to_pylist() == ["'=1", None, "ok"] and out.column("x").to_pylist() == [-1.0, 2.0, 3.0]
    assert out.schema == table.schema

"""Flat tables of an :class:`~server.exports.record.ExportTable`: Parquet (provenance in the schema
metadata, key ``liveline``) and CSV with a sidecar ``<file>.csv-metadata.json`` (the provenance and every
column's unit and meaning).

Vector features become one column per axis, named by the feature's names (``Fx_N``, ``line_offset_x_mm``…);
each frame also carries its episode's recording, line, case and take, and its contact class's description.

In the CSV, a text cell that a spreadsheet would run as a formula (it starts with ``=``, ``+``, ``-``, ``@``,
tab or carriage return) is prefixed with ``'`` (OWASP, "CSV Injection"): names come from clients (uploaded
datasets, line types). Number columns are left alone, so ``-1.5`` stays a number; Parquet keeps the text as is.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from server.exports.provenance import METADATA_KEY, provenance_json
from server.exports.record import TASKS, ExportTable

#: Suffix of the CSV sidecar (the W3C CSV-on-the-Web convention).
CSV_SIDECAR_SUFFIX = "-metadata.json"
#: A text cell matching this starts a spreadsheet formula (OWASP CSV Injection: = + - @ tab CR).
FORMULA_START = r"^[=+\-@\t\r]"
#: What such a cell is prefixed with: a spreadsheet then shows it as text.
FORMULA_ESCAPE = "'"


def _flat_columns(table: ExportTable) -> tuple[dict[str, Any], dict[str, str]]:
    """Columns by name and each column's description."""
    columns: dict[str, Any] = {}
    described: dict[str, str] = {}
    for name, feature in table.features.items():
        values = np.asarray(table.columns[name])
        if feature.shape == (1,):
            columns[name] = values.reshape(-1)
            described[name] = feature.description
        else:
            axis_names = feature.names or tuple(f"{name}_{i}" for i in range(feature.shape[0]))
            for i, axis in enumerate(axis_names):
                columns[axis] = values[:, i]
                described[axis] = f"{feature.description} — axis {axis}"
    episode_of = table.columns["episode_index"]
    for key in ("recording", "line", "case", "take", "source"):
        per_episode = np.array([getattr(e, key) for e in table.episodes])
        columns[key] = per_episode[episode_of] if len(per_episode) else per_episode
        described[key] = f"episode metadata: {key}"
    columns["contact_class_name"] = np.array(TASKS)[table.columns["contact_class"] - 1]
    described["contact_class_name"] = "the contact class's motion"
    return columns, described


def arrow_table(table: ExportTable) -> pa.Table:
    """The flat Arrow table with the provenance as schema metadata ``liveline``."""
    columns, _ = _flat_columns(table)
    arrow = pa.table({k: pa.array(v) for k, v in columns.items()})
    return arrow.replace_schema_metadata({METADATA_KEY: provenance_json(table.provenance)})


def write_parquet(table: ExportTable, path: Path) -> Path:
    pq.write_table(arrow_table(table), path)
    return Path(path)


def csv_sidecar(table: ExportTable, csv_name: str) -> dict[str, Any]:
    """The sidecar object: the CSV's columns (name, description) and the provenance."""
    _, described = _flat_columns(table)
    return {
        "url": csv_name,
        "tableSchema": {"columns": [{"name": k, "dc:description": v} for k, v in described.items()]},
        METADATA_KEY: table.provenance,
    }


def neutralise_formulas(arrow: pa.Table) -> pa.Table:
    """``arrow`` with every text cell that starts like a formula (:data:`FORMULA_START`) prefixed with
    :data:`FORMULA_ESCAPE`; columns of any other type are returned unchanged."""
    columns = []
    for column in arrow.columns:
        if pa.types.is_string(column.type) or pa.types.is_large_string(column.type):
            formula = pc.fill_null(pc.match_substring_regex(column, FORMULA_START), False)
            escaped = pc.binary_join_element_wise(FORMULA_ESCAPE, column, "")
            columns.append(pc.if_else(formula, escaped, column))
        else:
            columns.append(column)
    return pa.table(columns, names=arrow.column_names)


def write_csv(table: ExportTable, path: Path) -> list[Path]:
    """Write ``path`` (text cells neutralised, :func:`neutralise_formulas`) and its sidecar
    ``path + CSV_SIDECAR_SUFFIX``; returns both paths."""
    path = Path(path)
    arrow = arrow_table(table)
    pacsv.write_csv(neutralise_formulas(arrow.replace_schema_metadata(None)), path)
    sidecar = path.with_name(path.name + CSV_SIDECAR_SUFFIX)
    sidecar.write_text(json.dumps(csv_sidecar(table, path.name), indent=2, allow_nan=False), encoding="utf-8")
    return [path, sidecar]

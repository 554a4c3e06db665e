"""Dataset exports: a LeRobot v3.0 folder, robomimic-style HDF5, Parquet and CSV, at the 15 Hz feature rate
(``frames``) or the 1 kHz record (``raw``).

:func:`server.exports.record.build` turns a dataset (and its takes' traces) into one
:class:`~server.exports.record.ExportTable`; each writer lays that table out in its format. File names
inside an export are fixed here, never taken from a request.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from server.errors import Invalid
from server.exports.lerobot import write_lerobot, zip_folder
from server.exports.record import RATES, ExportTable, build
from server.exports.robomimic import write_robomimic
from server.exports.tabular import CSV_SIDECAR_SUFFIX, write_csv, write_parquet

__all__ = ["EXPORT_FORMATS", "RATES", "ExportTable", "build", "export_bytes", "write_export"]

#: Format → (media type of the single-file download, file name suffix).
EXPORT_FORMATS: dict[str, tuple[str, str]] = {
    "lerobot": ("application/zip", "-lerobot.zip"),
    "hdf5": ("application/x-hdf5", ".hdf5"),
    "parquet": ("application/vnd.apache.parquet", ".parquet"),
    "csv": ("text/csv", ".csv"),
    "csv-metadata": ("application/json", ".csv" + CSV_SIDECAR_SUFFIX),
}


def _check_format(fmt: str) -> None:
    if fmt not in EXPORT_FORMATS:
        raise Invalid(f"unknown export format {fmt!r}", field="format", allowed=", ".join(EXPORT_FORMATS))


def write_export(table: ExportTable, fmt: str, out_dir: Path, *, stem: str) -> list[Path]:
    """Write ``table`` in ``fmt`` under ``out_dir`` (created); returns the paths written.

    ``lerobot`` writes the folder ``out_dir`` itself (it must be empty or absent); the other formats write
    ``out_dir/<stem><suffix>`` (``csv`` also its sidecar).
    """
    _check_format(fmt)
    out_dir = Path(out_dir)
    if fmt == "lerobot":
        if out_dir.exists() and any(out_dir.iterdir()):
            raise Invalid(f"{out_dir} is not empty", field="out", allowed="an empty or new directory")
        return [write_lerobot(table, out_dir)]
    out_dir.mkdir(parents=True, exist_ok=True)
    if fmt == "hdf5":
        return [write_robomimic(table, out_dir / f"{stem}.hdf5")]
    if fmt == "parquet":
        return [write_parquet(table, out_dir / f"{stem}.parquet")]
    return write_csv(table, out_dir / f"{stem}.csv")


def export_bytes(table: ExportTable, fmt: str, *, stem: str) -> bytes:
    """One downloadable file of ``table`` in ``fmt``: the LeRobot folder zipped, or the single file."""
    _check_format(fmt)
    with tempfile.TemporaryDirectory(prefix="liveline-export-") as scratch:
        root = Path(scratch)
        if fmt == "lerobot":
            folder = write_lerobot(table, root / "dataset")
            return zip_folder(folder, root / "dataset.zip").read_bytes()
        if fmt in ("csv", "csv-metadata"):
            csv_path, sidecar = write_csv(table, root / f"{stem}.csv")
            return (csv_path if fmt == "csv" else sidecar).read_bytes()
        (path,) = write_export(table, fmt, root / "out", stem=stem)
        return path.read_bytes()

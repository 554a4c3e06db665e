"""``liveline export``: write a dataset as a LeRobot v3.0 folder, robomimic-style HDF5, Parquet or CSV."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

FORMATS = ("lerobot", "parquet", "csv", "hdf5")


def _load(spec: str) -> tuple[Any, dict[str, Any], str, str | None]:
    """``(dataset, traces, name, dataset_id)`` of a dataset ``.npz`` path or a dataset id in the database."""
    from server.exports.source import load_file, load_stored

    path = Path(spec)
    if path.suffix == ".npz" or path.exists():
        dataset, traces, name = load_file(path)
        return dataset, traces, name, None
    from server.jobs.executors import ThreadExecutor
    from server.services import Services
    from server.settings import Settings

    services = Services(Settings(), executor=ThreadExecutor())  # reads only: no job runs
    try:
        dataset, traces, name = load_stored(services, spec)
    finally:
        services.close()
    return dataset, traces, name, spec


def _export(args: argparse.Namespace) -> int:
    from server.exports import build, write_export

    with tqdm(total=3, desc="export", unit="step", file=sys.stderr, disable=args.quiet) as bar:
        bar.set_postfix_str("loading")
        dataset, traces, name, dataset_id = _load(args.dataset)
        bar.update(1)
        bar.set_postfix_str("building the 15 Hz frames" if args.rate == "frames" else "building the 1 kHz frames")
        with tqdm(desc="recordings", unit="rec", file=sys.stderr, leave=False, disable=args.quiet) as inner:

            def progress(done: int, total: int) -> None:
                inner.total = total
                inner.update(done - inner.n)

            table = build(dataset, args.rate, traces, dataset_id=dataset_id, progress=progress)
        bar.update(1)
        bar.set_postfix_str(f"writing {args.format}")
        stem = dataset_id or Path(args.dataset).stem
        paths = write_export(table, args.format, args.out, stem=f"{stem}-1khz" if args.rate == "raw" else stem)
        bar.update(1)
    summary = {
        "dataset": name,
        "format": args.format,
        "rate": args.rate,
        "fps": table.fps,
        "frames": len(table),
        "episodes": len(table.episodes),
        "written": [str(p) for p in paths],
    }
    print(json.dumps(summary, indent=2) if args.json else f"wrote {', '.join(summary['written'])}: "
          f"{summary['frames']} frames in {summary['episodes']} episodes at {table.fps:g} Hz")  # fmt: skip
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "export",
        help="export a dataset as LeRobot v3.0, robomimic HDF5, Parquet or CSV",
        description="Export a dataset: one episode per continuous take, with provenance (line type, protocol, "
        "seeds, code version, frame and units) in every format. DATASET is a dataset id in the server's "
        "database (LIVELINE_* settings) or a dataset .npz file from `liveline probe`.",
    )
    p.add_argument("dataset", metavar="DATASET", help="dataset id, or path to a dataset .npz (manifest beside it)")
    p.add_argument("--format", required=True, choices=FORMATS, help="output format")
    p.add_argument("--out", required=True, type=Path, help="output directory (lerobot: the dataset folder itself)")
    p.add_argument(
        "--rate",
        default="frames",
        choices=("frames", "raw"),
        help="frames: the 15 Hz feature samples (default); raw: the takes' 1 kHz record (needs stored traces)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_export)

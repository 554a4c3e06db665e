"""``liveline study``: the line-kind transfer study (one probed source line, many target lines)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def _study(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from server.cli.experiments import _controller, _steps
    from server.jobs.executors import DaskExecutor, ThreadExecutor
    from server.workflows.study import run_study
    from sim.catalog import builtin_lines, get_line
    from sim.conditions import get_condition
    from sim.correction_table import CorrectionTable
    from sim.errors import InvalidParameterError

    if args.table_mode != "restoring":
        raise InvalidParameterError(
            "table_mode", f"{args.table_mode!r} is not supported by the study", allowed="restoring"
        )
    source = get_line(args.source)
    targets = [get_line(spec) for spec in args.target] if args.target else list(builtin_lines().values())
    specs = args.condition or ["1", "2", "3"]
    conditions = [get_condition(spec) for spec in specs]
    names = [Path(spec).stem if spec.lower().endswith(".json") else spec for spec in specs]
    if args.scheduler == "threads":
        executor: DaskExecutor | ThreadExecutor = ThreadExecutor(max_workers=args.workers)
    else:
        executor = DaskExecutor(args.scheduler or None, n_workers=args.workers, worker_niceness=0)
    bars: dict[str, tqdm] = {}

    def progress(stage: str, done: int, total: int) -> None:
        if stage not in bars:
            bars[stage] = tqdm(total=total, desc=stage, file=sys.stderr, leave=True)
        bar = bars[stage]
        bar.total = total
        bar.n = done
        bar.refresh()

    started = time.perf_counter()
    try:
        report = run_study(
            source,
            targets,
            out_dir=args.out,
            seeds=args.seeds,
            conditions=conditions,
            condition_names=names,
            probe_seed=args.seed,
            config=_controller(args),
            table=CorrectionTable.restoring(**_steps(args)),
            map_tasks=lambda fn, tasks: executor.map(fn, tasks, key_prefix=f"study-{time.time_ns()}"),
            on_progress=progress,
        )
    finally:
        for bar in bars.values():
            bar.close()
        executor.close()
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, default=float))
    else:
        print(report.markdown())
        print(
            f"\n{time.perf_counter() - started:.0f} s; study.json, study.md, study.png and the resumable cache "
            f"in {args.out}"
        )
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from server.cli.experiments import _add_controller_options, _positive_int

    p = sub.add_parser(
        "study",
        help="line-kind transfer study: one probed source line, every target line, four models",
        description="Probe the source line and every target, train four LVQ models per target (source only, "
        "source + fuzzy virtual data, source + rescaled copy, the target's own probe) and insert each target "
        "over the conditions and N jittered seeds. Prints a Markdown table and writes study.json, study.md and "
        "a heat map (study.png); rerunning with the same --out resumes, skipping finished probes and cells.",
    )
    p.add_argument("--source", default="A", help="probed line: a built-in name or a JSON file (default A)")
    p.add_argument(
        "--target",
        action="append",
        metavar="NAME|FILE.json",
        help="target line (repeat; default: every built-in line type)",
    )
    p.add_argument("--seeds", type=_positive_int, default=10, help="insertions per cell (default 10)")
    p.add_argument(
        "--condition", action="append", help="initial condition 1, 2, 3 or a JSON file (repeat; default 1, 2 and 3)"
    )
    p.add_argument("--seed", type=int, default=0, help="probe / training / jitter seed (default 0)")
    p.add_argument("--out", type=Path, default=Path("study-out"), help="output and cache folder (default study-out)")
    p.add_argument("--workers", type=_positive_int, default=2, help="Dask worker processes (default 2)")
    p.add_argument(
        "--scheduler",
        default="",
        help="Dask scheduler address (default: a LocalCluster of --workers processes on 127.0.0.1; "
        "'threads' runs in this process)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    _add_controller_options(p)
    p.set_defaults(func=_study)

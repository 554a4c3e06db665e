"""``liveline study``: the line-kind transfer study (one probed source line, many target lines)."""

from __future__ import annotations

import argparse
import json
import socket
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import urlsplit

from server.cli.checks import output_dir, positive_int, seed
from server.errors import Invalid

if TYPE_CHECKING:
    from server.jobs.executors import DaskExecutor

#: Schemes of a Dask scheduler address ``liveline study`` accepts.
SCHEDULER_SCHEMES = ("tcp", "tls")
_SCHEDULER_FORM = "'' (a LocalCluster), 'threads', or tcp://host:port (port 1..65535)"
#: How long the scheduler's port may take to accept a TCP connection before ``--scheduler`` is refused, s.
CONNECT_TIMEOUT_S = 10.0
#: How long Dask's client may take for its handshake once the port accepted, s (its own timeout is 30 s).
HANDSHAKE_TIMEOUT_S = 35.0


def scheduler_address(text: str) -> tuple[str, int] | None:
    """``(host, port)`` of a ``--scheduler`` address, or None for ``''`` and ``'threads'`` (no address).

    Raises:
        Invalid: ``field="--scheduler"`` when ``text`` is not of the form ``tcp://host:port``.
    """
    if text in ("", "threads"):
        return None
    parts = urlsplit(text)
    try:
        port = parts.port
    except ValueError:  # a port that is not a number or out of 0..65535
        port = None
    if parts.scheme not in SCHEDULER_SCHEMES or not parts.hostname or port is None or not 1 <= port <= 65535:
        raise Invalid(f"{text!r} is not a scheduler address", field="--scheduler", allowed=_SCHEDULER_FORM)
    if parts.path not in ("", "/") or parts.query or parts.fragment:
        raise Invalid(f"{text!r} has more than scheme://host:port", field="--scheduler", allowed=_SCHEDULER_FORM)
    return parts.hostname, port


def connect_scheduler(executor: DaskExecutor, host: str, port: int) -> None:
    """Connect ``executor`` to its scheduler now, so an unreachable one fails before any work.

    A plain TCP connect (at most :data:`CONNECT_TIMEOUT_S`) answers a refused or filtered port at once. Dask's
    client then does the handshake in a daemon thread given :data:`HANDSHAKE_TIMEOUT_S`: against a port that
    accepts but never answers (not a scheduler) ``distributed.Client`` waits forever, its own 30 s timeout
    notwithstanding, and a daemon thread does not keep the process alive. On failure the executor is closed
    (unless the handshake is still stuck holding it; the process is about to exit anyway).

    Raises:
        Invalid: ``field="--scheduler"`` naming the address and why it could not be reached.
    """
    failure: list[BaseException] = []

    def handshake() -> None:
        try:
            executor.client()
        except BaseException as exc:  # handed to the caller's thread, which reports it
            failure.append(exc)

    reason = None
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
    if reason is None:
        thread = threading.Thread(target=handshake, name="liveline-scheduler-handshake", daemon=True)
        thread.start()
        thread.join(HANDSHAKE_TIMEOUT_S)
        if thread.is_alive():
            reason = f"no Dask handshake within {HANDSHAKE_TIMEOUT_S:g} s (is it a Dask scheduler?)"
        elif failure:
            if not isinstance(failure[0], (OSError, TimeoutError, ValueError)):
                raise failure[0]  # not a connection problem: a bug, with its traceback
            reason = str(failure[0]).splitlines()[0] if str(failure[0]) else type(failure[0]).__name__
            executor.close()
        else:
            return
    else:
        executor.close()
    raise Invalid(
        f"cannot reach the Dask scheduler at {executor.address}: {reason}",
        field="--scheduler",
        allowed="a running scheduler (`dask scheduler`), or '' / 'threads'",
    )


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
    address = scheduler_address(args.scheduler)
    if args.scheduler == "threads":
        executor: DaskExecutor | ThreadExecutor = ThreadExecutor(max_workers=args.workers)
    else:
        executor = DaskExecutor(args.scheduler or None, n_workers=args.workers, worker_niceness=0)
        if address is not None:
            connect_scheduler(executor, *address)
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
        # After the scheduler answered (nothing is created for a wrong address), before any work.
        output_dir(args.out, "--out", files=("study.json", "study.md", "study.png"))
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
    from server.cli.experiments import _add_controller_options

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
    p.add_argument("--seeds", type=positive_int, default=10, help="insertions per cell (default 10)")
    p.add_argument(
        "--condition", action="append", help="initial condition 1, 2, 3 or a JSON file (repeat; default 1, 2 and 3)"
    )
    p.add_argument("--seed", type=seed, default=0, help="probe / training / jitter seed (default 0)")
    p.add_argument("--out", type=Path, default=Path("study-out"), help="output and cache folder (default study-out)")
    p.add_argument("--workers", type=positive_int, default=2, help="Dask worker processes (default 2)")
    p.add_argument(
        "--scheduler",
        default="",
        help="Dask scheduler address tcp://host:port (default: a LocalCluster of --workers processes on "
        "127.0.0.1; 'threads' runs in this process)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    _add_controller_options(p)
    p.set_defaults(func=_study)

"""``liveline bench``: performance benchmarks from the command line (JSON on stdout).

The benchmarks are the repository's ``benchmarks`` package (not installed with the wheel), run as
``python -m benchmarks.<name>`` in a child process from the source checkout that holds this ``server``
package, so that nothing is added to this process's import path and the benchmark's process is its own.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

#: The source checkout: the directory holding the ``server`` and ``benchmarks`` packages.
SOURCE_ROOT = Path(__file__).resolve().parents[2]


def run_benchmark(name: str, arguments: list[str]) -> int:
    """Run ``python -m benchmarks.<name> *arguments`` from the checkout; its stdout is printed here.

    Returns the benchmark's exit code, or 2 with a message on stderr when the checkout has no such benchmark.
    """
    if not (SOURCE_ROOT / "benchmarks" / f"{name}.py").is_file():
        print(
            f"liveline bench: error: benchmarks/{name}.py not found under {SOURCE_ROOT}: run from a source checkout",
            file=sys.stderr,
        )
        return 2
    proc = subprocess.run(
        [sys.executable, "-m", f"benchmarks.{name}", *arguments],
        cwd=SOURCE_ROOT,
        stdout=subprocess.PIPE,
        text=True,
        check=False,
    )
    print(proc.stdout, end="")
    return proc.returncode


def _sim(args: argparse.Namespace) -> int:
    if args.repeats < 1:
        print("liveline bench sim: error: --repeats must be >= 1", file=sys.stderr)
        return 2
    from sim.buildability import check_buildable
    from sim.catalog import get_line

    # Checked here, not only in the child: a wrong name, a broken file or a line the cell cannot hold is one
    # error line (SimError, exit 2) before a process starts. Anything the child finds it reports the same way.
    check_buildable(get_line(args.line))
    # The child runs in the checkout: a line-type file named relative to the caller's directory is resolved here.
    line = str(Path(args.line).resolve()) if Path(args.line).is_file() else args.line
    arguments = ["--repeats", str(args.repeats), "--line", line] + (["--json"] if args.json else [])
    return run_benchmark("bench_sim", arguments)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        "bench",
        help="run performance benchmarks (JSON output)",
        description="Performance benchmarks; medians over repeats, baselines in the same run.",
    )
    bench_sub = parser.add_subparsers(dest="bench_command", metavar="BENCHMARK")
    bench_sub.required = True
    p_sim = bench_sub.add_parser(
        "sim",
        help="full Type A insertion episode vs bare mj_step: steps/s, real-time factor, overhead",
        description="Time a full headless insertion episode (controllers, sensor, events) against bare mj_step "
        "replaying the same valve commands on the same model, interleaved. Prints JSON.",
    )
    p_sim.add_argument("--repeats", type=int, default=5, help="timed repeats (median reported), default 5")
    p_sim.add_argument("--line", default="A", help="built-in line type name or JSON file, default A")
    p_sim.add_argument("--json", action="store_true", help="compact one-line JSON (default: indented)")
    p_sim.set_defaults(func=_sim)

"""``liveline bench``: performance benchmarks from the command line (JSON on stdout).

The benchmark scripts live in the repository's ``benchmarks/`` package (not installed with the wheel);
this command finds it next to the installed ``server`` package, i.e. in a source checkout.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path


def _benchmark_module(name: str):
    root = Path(__file__).resolve().parents[2]
    if not (root / "benchmarks" / f"{name}.py").is_file():
        raise FileNotFoundError(f"benchmarks/{name}.py not found under {root}: run from a source checkout")
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return importlib.import_module(f"benchmarks.{name}")


def _sim(args: argparse.Namespace) -> int:
    if args.repeats < 1:
        print("liveline bench sim: error: --repeats must be >= 1", file=sys.stderr)
        return 2
    try:
        bench = _benchmark_module("bench_sim")
    except FileNotFoundError as exc:
        print(f"liveline bench sim: error: {exc}", file=sys.stderr)
        return 2
    result = bench.run(args.repeats, args.line)
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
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

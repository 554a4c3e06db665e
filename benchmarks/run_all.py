"""Run every benchmark in turn, each in its own process, and write their JSON to ``benchmarks/results/``.

``python -m benchmarks.run_all [--only sim --only lvq ...]``. Each benchmark measures its own baseline in the
same run; this script only sequences them, so that one benchmark's processes never disturb another's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

BENCHMARKS = ("sim", "lvq", "fuzzy", "server", "studio")
RESULTS_DIR = Path(__file__).resolve().parent / "results"
#: The source checkout the benchmarks are imported from (``python -m benchmarks.<name>`` runs there).
SOURCE_ROOT = Path(__file__).resolve().parents[1]


def _parse_json(stdout: str) -> object:
    """The benchmark's JSON: the whole output, or its last line when progress text came before it."""
    try:
        return json.loads(stdout)
    except json.JSONDecodeError:
        return json.loads(stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.run_all", description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=BENCHMARKS, action="append", help="run only these (repeatable)")
    args = parser.parse_args(argv)
    RESULTS_DIR.mkdir(exist_ok=True)
    failed = []
    for name in args.only or BENCHMARKS:
        started = time.perf_counter()
        print(f"benchmark {name} ...", file=sys.stderr, flush=True)
        proc = subprocess.run(
            [sys.executable, "-m", f"benchmarks.bench_{name}", "--json"],
            cwd=SOURCE_ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        elapsed = time.perf_counter() - started
        if proc.returncode != 0:
            failed.append(name)
            print(
                f"benchmark {name} failed ({proc.returncode}) after {elapsed:.0f} s:\n{proc.stderr[-2000:]}",
                file=sys.stderr,
            )
            continue
        result = _parse_json(proc.stdout)
        (RESULTS_DIR / f"{name}.json").write_text(json.dumps(result, indent=2))
        print(f"benchmark {name} done in {elapsed:.0f} s -> {RESULTS_DIR / (name + '.json')}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

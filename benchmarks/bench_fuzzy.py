"""Benchmark of the fuzzy virtual-data generator (paper, Section 5).

Measures, in one run on the same data and rule base:

* generation of 5400 virtual samples (rule-base design + sampling + Larsen inference), median over
  ``--repeats`` (target <= 0.2 s);
* per-sample inference time of the vectorised Larsen system (batch of 5400, and one sample per call)
  against skfuzzy's ``ControlSystemSimulation`` on the same 18 rules, one sample per ``compute()``, on
  ``--cs-samples`` samples only (target >= 100x). skfuzzy's control module cannot do product
  implication, so its system uses min implication (product AND as ours);
* agreement of the two on the class output, and the fuzzy system's accuracy on its own source data.

Data: a synthetic 18-case probe of 5400 samples (``tests/learning/fuzzy_data.py``), or ``--dataset
PATH.npz`` with arrays ``X`` (n, 5) and ``y`` (n,) such as a saved measured Dataset.

    .venv/bin/python -m benchmarks.bench_fuzzy [--repeats N] [--cs-samples N] [--dataset PATH] [--seed S] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from skfuzzy import control as ctrl

from learning.fuzzy import FuzzyRuleBase, force_scale, generate_virtual, wrench_ratios
from learning.fuzzy.reference import control_system, simulate_control_system

#: The paper's lines (sim/data/lines.json): the benchmark scales Type A data to Type B.
TYPE_A = {"bending_stiffness_Nm2": 12.0, "clearance_mm": 1.0}
TYPE_B = {"bending_stiffness_Nm2": 2.5, "clearance_mm": 1.0}


def _load(path: Path | None, seed: int) -> tuple[np.ndarray, np.ndarray, str]:
    if path is None:
        from tests.learning.fuzzy_data import synthetic_probe

        X, y = synthetic_probe(300, rng=seed)
        return X, y, "synthetic 18 x 300"
    with np.load(path, allow_pickle=False) as data:
        return np.asarray(data["X"], dtype=np.float64), np.asarray(data["y"], dtype=np.int64), str(path)


def _median_time(fn: Callable[[], object], repeats: int) -> tuple[float, list[float]]:
    times: list[float] = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def run(*, repeats: int, cs_samples: int, dataset: Path | None, seed: int) -> dict[str, Any]:
    X, y, source = _load(dataset, seed)
    scale = force_scale(TYPE_A, TYPE_B)
    rule_base = FuzzyRuleBase.from_measurements(X, y)
    accuracy = float(np.mean(rule_base.infer(X).classes == y))

    generate_virtual(X, y, scale=scale, rng=seed)  # warm-up: first-touch allocations
    rngs = iter(range(seed + 1, seed + 1 + repeats))
    gen_median, gen_times = _median_time(
        lambda: generate_virtual(X, y, scale=scale, n_samples=5400, rng=next(rngs)), repeats
    )
    virtual_X, virtual_y = generate_virtual(X, y, scale=scale, n_samples=5400, rng=seed)
    counts = np.bincount(virtual_y, minlength=19)[1:]

    batch_median, _ = _median_time(lambda: rule_base.infer(virtual_X), repeats)
    ours_batch = batch_median / len(virtual_X)
    singles = virtual_X[:200]
    single_median, _ = _median_time(lambda: [rule_base.infer(row) for row in singles], max(3, repeats // 2))
    ours_single = single_median / len(singles)

    picks = np.random.default_rng(seed).choice(len(virtual_X), cs_samples, replace=False)
    ratios = wrench_ratios(virtual_X[picks], length_m=rule_base.length_m)
    ours = rule_base.infer_ratios(ratios).classes
    start = time.perf_counter()
    system = control_system(rule_base)
    build_s = time.perf_counter() - start
    # Default settings: the inputs are all distinct, so its result cache never answers for it.
    simulation = ctrl.ControlSystemSimulation(system)
    per_sample: list[float] = []
    labels: list[int] = []
    with warnings.catch_warnings():
        # skfuzzy 0.5 passes `out` positionally to NumPy (DeprecationWarning on NumPy >= 2.4).
        warnings.simplefilter("ignore", DeprecationWarning)
        for r in ratios:
            start = time.perf_counter()
            try:
                label = simulate_control_system(simulation, r)[1]
            except (ValueError, AssertionError):  # no rule fired for an output: skfuzzy has no centroid
                label = 0
            per_sample.append(time.perf_counter() - start)
            labels.append(label)
    cs_per_sample = statistics.median(per_sample)
    theirs = np.array(labels)
    return {
        "benchmark": "fuzzy",
        "data": source,
        "n_source": int(len(X)),
        "repeats": repeats,
        "seed": seed,
        "scale_A_to_B": scale,
        "source_accuracy": accuracy,
        "generation_5400_s": {"median": gen_median, "min": min(gen_times), "target_max": 0.2},
        "virtual_class_counts": {
            "min": int(counts.min()),
            "max": int(counts.max()),
            "missing": int(np.sum(counts == 0)),
        },
        "per_sample_s": {
            "ours_batch_5400": ours_batch,
            "ours_single_call": ours_single,
            "skfuzzy_control_system": cs_per_sample,
            "skfuzzy_samples_timed": int(cs_samples),
            "skfuzzy_build_s": build_s,
        },
        "speedup": {
            "batch_vs_skfuzzy": cs_per_sample / ours_batch,
            "single_call_vs_skfuzzy": cs_per_sample / ours_single,
            "target_min": 100.0,
        },
        "class_agreement_with_skfuzzy_min_implication": float(np.mean(theirs == ours)),
        "skfuzzy_failures": int(np.sum(theirs == 0)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_fuzzy", description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per measurement (median reported)")
    parser.add_argument("--cs-samples", type=int, default=200, help="samples run through skfuzzy's ControlSystem")
    parser.add_argument(
        "--dataset", type=Path, default=None, help=".npz with X (n, 5) and y (n,) instead of synthetic data"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic data and the generator")
    parser.add_argument("--json", action="store_true", help="print one JSON object only")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.cs_samples < 1:
        parser.error("--repeats and --cs-samples must be >= 1")
    result = run(repeats=args.repeats, cs_samples=args.cs_samples, dataset=args.dataset, seed=args.seed)
    if args.json:
        print(json.dumps(result))
    else:
        print(json.dumps(result, indent=2))
        gen, speed = result["generation_5400_s"], result["speedup"]
        print(
            f"generation 5400: {gen['median'] * 1e3:.1f} ms median (target <= 200 ms); "
            f"speed-up vs skfuzzy: {speed['batch_vs_skfuzzy']:.0f}x batch, "
            f"{speed['single_call_vs_skfuzzy']:.0f}x single call (target >= 100x)",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

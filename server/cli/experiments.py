"""``liveline probe | generate | train | insert | paper | sweep``: the paper's experiments from the command line.

Each command works on files (datasets and models are ``.npz`` + JSON manifest pairs) and goes through
``server.workflows``; progress bars go to stderr, results to stdout (``--json`` for machine use). Every
option, input and output path is checked (:mod:`server.cli.checks`) before any simulation or training
starts, and a progress bar opens only after that.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server.cli.checks import output_dir, output_file, output_pair, positive_int, seed, step
from server.workflows.parallel import default_workers

if TYPE_CHECKING:
    from sim.controller_config import ControllerConfig
    from sim.correction_table import CorrectionTable
    from sim.discrete_event import Decision
    from sim.episode import Observation


def _add_controller_options(p: argparse.ArgumentParser) -> None:
    from server.workflows.insertion import CONTROLLER_DEFAULTS, STEP_DEFAULTS
    from sim.controller_config import ROLL_SOURCES

    config, steps = CONTROLLER_DEFAULTS, STEP_DEFAULTS
    p.add_argument(
        "--table-mode",
        choices=("restoring", "posterior"),
        default="restoring",
        help="correction table: plain restoring, or restoring in expectation over the model's "
        "validation confusion (default restoring)",
    )
    p.add_argument(
        "--rate-hz",
        type=float,
        default=config["rate_hz"],
        help=f"discrete-event rate, Hz (default {config['rate_hz']:g})",
    )
    p.add_argument(
        "--deadband-N",
        type=float,
        default=config["deadband_force_N"],
        help=f"lateral-force deadband, N (default {config['deadband_force_N']:g})",
    )
    p.add_argument(
        "--step-x-mm",
        type=step,
        default=steps["step_x_mm"],
        help=f"x offset step per event, 0..5 mm (default {steps['step_x_mm']:g})",
    )
    p.add_argument(
        "--step-z-mm",
        type=step,
        default=steps["step_z_mm"],
        help=f"z offset step per event, 0..5 mm (default {steps['step_z_mm']:g})",
    )
    p.add_argument(
        "--step-roll-deg",
        type=step,
        default=steps["step_roll_deg"],
        help=f"sleeve roll step per event of the class rule, 0..5 deg (default {steps['step_roll_deg']:g}; "
        "--roll-source class)",
    )
    p.add_argument(
        "--roll-source",
        choices=ROLL_SOURCES,
        default=config["roll_source"],
        help="where the sleeve roll step comes from: the moment about the sleeve entrance"
        f"{' (default)' if config['roll_source'] == 'entrance_moment' else ''} or the recognised class's roll "
        f"sign{' (default)' if config['roll_source'] == 'class' else ''}, the paper's literal rule",
    )
    p.add_argument(
        "--roll-gain-deg-per-Nm",
        type=float,
        default=config["roll_gain_deg_per_Nm"],
        help=f"roll step per N·m of moment about the entrance, deg (default {config['roll_gain_deg_per_Nm']:g}; "
        "entrance_moment)",
    )


def _controller(args: argparse.Namespace) -> ControllerConfig:
    from sim.controller_config import ControllerConfig

    return ControllerConfig(
        rate_hz=args.rate_hz,
        deadband_force_N=args.deadband_N,
        roll_source=args.roll_source,
        roll_gain_deg_per_Nm=args.roll_gain_deg_per_Nm,
    )


def _steps(args: argparse.Namespace) -> dict[str, float]:
    return {"step_x_mm": args.step_x_mm, "step_z_mm": args.step_z_mm, "step_roll_deg": args.step_roll_deg}


def _probe(args: argparse.Namespace) -> int:
    from server.workflows.probe import record_probe
    from sim.catalog import get_line

    output_pair(args.out, "--out")
    if args.plot is not None:
        output_file(args.plot, "--plot", suffixes=(".png",), others=[("--out", p) for p in _pair(args.out)])
    line = get_line(args.line)
    started = time.perf_counter()
    result = record_probe(line, seed=args.seed, progress=True, workers=args.workers)
    path = result.dataset.save(args.out)
    if args.plot is not None:
        from server.workflows.figures import plot_probe_summary

        plot_probe_summary(result.dataset, args.plot)
    summary = {
        "out": str(path),
        "plot": None if args.plot is None else str(args.plot),
        "line": line.name,
        "n_samples": len(result.dataset),
        "n_flagged": result.audit["n_flagged"],
        "flagged_per_case": result.audit["flagged_per_case"],
        "take_ends": result.audit["take_ends"],
        "seconds": round(time.perf_counter() - started, 1),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"wrote {path}: {summary['n_samples']} samples of line {line.name}, "
            f"{summary['n_flagged']} flagged by the label audit ({summary['seconds']} s)"
        )
        for example in result.audit["examples"][:3]:
            print(f"  flagged: {example}")
        if args.plot is not None:
            print(f"  per-case features (Fig. 8 for all cases): {args.plot}")
    return 0


def _generate(args: argparse.Namespace) -> int:
    from learning.dataset import MAX_SAMPLES, Dataset
    from server.errors import Invalid
    from server.workflows.generation import generate_for_line
    from sim.catalog import get_line

    if args.n > MAX_SAMPLES:
        raise Invalid(f"{args.n} samples is too many", field="--n", allowed=f"1..{MAX_SAMPLES} (the dataset row limit)")
    inputs = [("--source", args.source)] + ([("--calibration", args.calibration)] if args.calibration else [])
    output_pair(args.out, "--out", inputs=inputs)
    source = Dataset.load(args.source)
    target = get_line(args.target)
    calibration = Dataset.load(args.calibration) if args.calibration else None
    virtual = generate_for_line(source, target, n_samples=args.n, seed=args.seed, calibration=calibration)
    path = virtual.save(args.out)
    if args.json:
        summary = {
            "dataset": str(path),
            "line": target.name,
            "n_samples": len(virtual),
            "scale": virtual.meta["scale"],
            "calibrated": virtual.meta["calibrated"],
            "counts_per_class": virtual.manifest()["counts_per_class"],
            "classes_missing": virtual.meta["classes_missing"],
        }
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"wrote {path}: {len(virtual)} virtual samples for line {target.name} "
            f"(magnitude scale {virtual.meta['scale']:.3f})"
        )
    return 0


def _train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from learning.dataset import Dataset
    from learning.model_file import save_model
    from server.workflows.training import train_model

    _check_training_options(args)
    output_pair(args.out, "--out", inputs=[("--data", p) for p in args.data])
    datasets = [Dataset.load(p) for p in args.data]
    bars: list[Any] = []  # opened at the first progress report, i.e. once train_model has checked its inputs

    def progress(fraction: float, message: str) -> None:
        if not bars:
            # The message goes in ``desc``: tqdm prefixes a postfix with ", ".
            bars.append(
                tqdm(total=1.0, file=sys.stderr, leave=False, bar_format="train {percentage:3.0f}%|{bar}| {desc}")
            )
        bars[0].n = fraction
        bars[0].set_description_str(message, refresh=False)
        bars[0].refresh()

    try:
        result = train_model(
            datasets,
            n_prototypes=args.prototypes,
            learning_rate=args.lr,
            epochs=args.epochs,
            seed=args.seed,
            on_progress=progress,
            algorithm=args.algorithm,
            lr_schedule=args.lr_schedule,
            select_epochs=args.select_epochs,
        )
    finally:
        for bar in bars:  # leave=False: closing clears the line, so an error starts on a clean one
            bar.close()
    provenance = {"datasets": [d.meta.get("name") for d in datasets], "seed": args.seed}
    path = save_model(
        result.model,
        args.out,
        metrics={k: result.metrics[k] for k in ("accuracy", "train_accuracy", "n_samples", "confusion")},
        provenance=provenance,
    )
    if args.json:
        print(json.dumps({"out": str(path), **{k: v for k, v in result.metrics.items() if k != "confusion"}}, indent=2))
    else:
        # With no held-out takes ``accuracy`` is the training accuracy (training.py); do not call it validation.
        validation = (
            f"validation accuracy {100 * result.metrics['accuracy']:.1f} %"
            if result.metrics.get("n_validation", 0) > 0
            else "no validation split (too few takes to hold any out)"
        )
        print(
            f"wrote {path}: {validation} "
            f"(train {100 * result.metrics['train_accuracy']:.1f} %, {result.metrics['n_samples']} samples, "
            f"{result.metrics['n_excluded_flagged']} flagged left out)"
        )
    return 0


def _check_training_options(args: argparse.Namespace) -> None:
    """What ``LVQClassifier`` would refuse at its first fit, checked before the datasets load and the bar
    opens; raises :class:`server.errors.Invalid` naming the option."""
    from learning.lvq import ALGORITHMS, LR_SCHEDULES
    from learning.model_file import MAX_PROTOTYPES
    from server.errors import Invalid

    if args.prototypes > MAX_PROTOTYPES:
        # The model loader refuses more (learning.model_file), so such a model could never be used.
        raise Invalid(
            f"{args.prototypes} is too many", field="--prototypes", allowed=f"1..{MAX_PROTOTYPES}, at most the samples"
        )
    if not 0.0 < args.lr <= 1.0:  # also refuses NaN
        raise Invalid(f"{args.lr:g} is out of range", field="--lr", allowed="0 < lr <= 1")
    if args.algorithm not in ALGORITHMS:
        raise Invalid(f"{args.algorithm!r} is not an algorithm", field="--algorithm", allowed=", ".join(ALGORITHMS))
    if args.lr_schedule not in LR_SCHEDULES:
        raise Invalid(f"{args.lr_schedule!r} is not a schedule", field="--lr-schedule", allowed=", ".join(LR_SCHEDULES))


def _table(args: argparse.Namespace, manifest: dict[str, Any]) -> CorrectionTable:
    from sim.correction_table import CorrectionTable
    from sim.errors import InvalidParameterError

    if args.table_mode == "posterior":
        confusion = manifest.get("metrics", {}).get("confusion")
        if confusion is None:
            raise InvalidParameterError(
                "table_mode",
                "the model file has no validation confusion matrix",
                allowed="restoring, or a model written by `liveline train`",
            )
        return CorrectionTable.from_confusion(confusion, **_steps(args))
    return CorrectionTable.restoring(**_steps(args))


def _insert(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from learning.model_file import load_model
    from server.workflows.insertion import run_insertion
    from sim.catalog import get_line
    from sim.conditions import get_condition

    model, manifest = load_model(args.model)
    table = _table(args, manifest)
    line = get_line(args.line)
    condition = get_condition(args.condition)
    config = _controller(args)  # checked before the bar opens
    bar = tqdm(
        desc="insert", unit=" sim s", file=sys.stderr, leave=False, bar_format="{desc}: {n:.1f}{unit} [{elapsed}]"
    )

    def tick(obs: Observation, decision: Decision | None) -> None:
        if decision is not None:
            bar.n = obs.time_s
            bar.refresh()

    try:
        result = run_insertion(
            model, line, condition, seed=args.seed, on_tick=tick, trace_every=0, table=table, config=config
        )
    finally:
        bar.close()
    summary = result.summary()
    summary["decisions"] = [{"time_s": round(d["time_s"], 3), "label": d["label"]} for d in result.decisions]
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"{'SUCCESS' if result.success else 'FAILED'}: event {result.event}, time "
            f"{result.insertion_time_s:.2f} s, final depth {1000 * result.final_depth_m:.1f} of "
            f"{1000 * result.sleeve_length_m:.0f} mm, max |F| {result.max_force_N:.1f} N"
        )
        for entry in result.timeline:
            print(f"  {entry['time_s']:7.3f} s  {entry['kind']:5s}  {entry['detail']}")
    return 0 if result.success else 1


def _paper(args: argparse.Namespace) -> int:
    from server.workflows.paper import run_paper
    from sim.catalog import get_line
    from sim.conditions import get_condition
    from sim.correction_table import CorrectionTable

    output_dir(args.out, "--out", files=("paper.json", "table.md", "REPORT.md"))
    output_dir(args.out / "data", "--out")
    specs = args.condition or ["1", "2", "3"]
    conditions = [get_condition(spec) for spec in specs]
    names = [Path(spec).stem if spec.lower().endswith(".json") else spec for spec in specs]
    line_a, line_b, config = get_line(args.line_a), get_line(args.line_b), _controller(args)
    # run_paper builds the tables after both probes and the training; the same steps fail here at once. A
    # posterior row is a convex mix of restoring rows, so the restoring table bounds both modes.
    CorrectionTable.restoring(**_steps(args))
    report = run_paper(
        seeds=args.seeds,
        out_dir=args.out,
        workers=args.workers,
        progress=True,
        line_a=line_a,
        line_b=line_b,
        conditions=conditions,
        condition_names=names,
        probe_seed=args.seed,
        table_mode=args.table_mode,
        steps=_steps(args),
        config=config,
    )
    if args.json:
        print(json.dumps({k: v for k, v in report.to_dict().items()}, indent=2, default=str))
    else:
        print(report.table_text())
        print()
        for name, info in report.models.items():
            print(
                f"{name}: validation accuracy {100 * info['validation_accuracy']:.1f} %, on A's probe "
                f"{100 * info['accuracy_on_A_probe']:.1f} %, on B's probe {100 * info['accuracy_on_B_probe']:.1f} %"
            )
        print(
            f"figures and paper.json in {args.out}; timings (s): "
            + ", ".join(f"{k} {v:.0f}" for k, v in report.timings_s.items())
        )
    return 0


#: What ``sweep`` writes into ``--out``.
_SWEEP_FILES = ("sweep.json", "sweep.md", "sweep.png")
#: Every finished insertion of ``sweep``, in ``--out``: a rerun of the same sweep resumes from it.
_SWEEP_LOG = "cache/insertions.jsonl"


def _pair(path: Path) -> tuple[Path, Path]:
    from learning.safe_npz import file_pair

    return file_pair(path)


def _sweep(args: argparse.Namespace) -> int:
    from learning.model_file import load_model_bytes
    from learning.safe_npz import read_pair
    from server.workflows.condition_sweep import condition_grid, run_condition_sweep
    from server.workflows.figures import plot_sweep
    from server.workflows.task_log import TaskLog
    from sim.catalog import get_line

    output_dir(args.out, "--out", files=_SWEEP_FILES)
    npz, manifest_text = read_pair(args.model)
    _, manifest = load_model_bytes(npz, manifest_text)  # validates the pair before any worker starts
    line = get_line(args.line)
    conditions = condition_grid(args.x_offset_mm, args.z_offset_mm, args.roll_deg)
    table, config = _table(args, manifest), _controller(args)
    log = TaskLog(args.out / _SWEEP_LOG)
    logged_before = len(log.entries())
    started = time.perf_counter()
    report = run_condition_sweep(
        npz,
        manifest_text,
        line,
        conditions,
        seeds=args.seeds,
        baseline=args.baseline,
        table=table,
        config=config,
        jitter_mm=args.jitter_mm,
        jitter_deg=args.jitter_deg,
        workers=args.workers,
        progress=True,
        log=log,
    )
    total = len(report.cells) * report.seeds
    resumed = total - (len(log.entries()) - logged_before)
    (args.out / "sweep.json").write_text(json.dumps(report.to_dict(), indent=2), encoding="utf-8")
    (args.out / "sweep.md").write_text(report.table_text() + "\n", encoding="utf-8")
    figure = plot_sweep(report, args.out / "sweep.png")
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(report.table_text())
        print(
            f"\n{total} insertions ({resumed} from the log of an earlier run) in {time.perf_counter() - started:.0f} s; "
            f"sweep.json, sweep.md{', sweep.png' if figure else ''} in {args.out}"
        )
    return 0


#: What an interrupted command says it kept (``server.cli.main`` prints it after ``interrupted``).
_NOTHING_WRITTEN = "nothing written"


def _add_train_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, action="append", type=Path, help="dataset (repeat for more)")
    p.add_argument("--out", required=True, type=Path, help="output model path (MODEL.npz)")
    p.add_argument(
        "--prototypes",
        type=positive_int,
        default=30,
        help="competitive neurons, at least one per class, at most 10000 and the samples (default 30)",
    )
    p.add_argument("--lr", type=float, default=0.01, help="learning rate (default 0.01)")
    p.add_argument("--epochs", type=positive_int, default=100, help="training epochs (default 100)")
    # Values are checked by LVQClassifier (importing it here would load numba for every command).
    p.add_argument("--algorithm", default="glvq", help="glvq (default), olvq1 or lvq1 (MATLAB learnlv1)")
    p.add_argument("--lr-schedule", default="linear", help="linear (default) or constant (MATLAB)")
    p.add_argument(
        "--select-epochs", action="store_true", help="train the best of 1, 2, 5, ... epochs on the held-out takes"
    )
    p.add_argument("--seed", type=seed, default=0, help="seed (default 0)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")


def _register_probe(sub: argparse._SubParsersAction[argparse.ArgumentParser], workers: int) -> None:
    p = sub.add_parser(
        "probe",
        help="run the scripted operator: the 18-case probe of a line type, recorded as a dataset",
        description="Record the 18 probe cases (paper Section 3.3) with the scripted operator "
        "and save the labelled feature dataset (.npz + .json).",
    )
    p.add_argument("--line", required=True, help="built-in line name (A, B, …) or a line-type JSON file")
    p.add_argument("--out", required=True, type=Path, help="output dataset path (DATA.npz)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the operator and the episodes (default 0)")
    p.add_argument("--workers", type=positive_int, default=workers, help=f"processes (default {workers})")
    p.add_argument(
        "--plot", type=Path, help="also write a PNG of each case's feature mean ± spread (Fig. 8 for all 18 cases)"
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=_probe, interrupted=_NOTHING_WRITTEN)


def _register_generate(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "generate",
        help="fuzzy virtual training data for another line type",
        description="Generate virtual LVQ training data for a target line type from a measured "
        "dataset by fuzzy inference (paper Section 5).",
    )
    p.add_argument("--source", required=True, type=Path, help="measured dataset (from `liveline probe`)")
    p.add_argument("--target", required=True, help="target line name or line-type JSON file")
    p.add_argument("--out", required=True, type=Path, help="output dataset path (VIRTUAL.npz)")
    p.add_argument("--n", type=positive_int, default=5400, help="virtual samples, 1..500000 (default 5400)")
    p.add_argument("--calibration", type=Path, help="optional short measured recording of the target")
    p.add_argument("--seed", type=seed, default=0, help="seed (default 0)")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=_generate, interrupted=_NOTHING_WRITTEN)


def _register_train(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "train",
        help="train the LVQ contact-state classifier",
        description="Train the LVQ network (paper: 30 neurons, lr 0.01) on one or more datasets; "
        "samples flagged by the label audit are left out.",
    )
    _add_train_options(p)
    p.set_defaults(func=_train, interrupted=_NOTHING_WRITTEN)


def _register_insert(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "insert",
        help="run one autonomous insertion with a trained model",
        description="Insert a line with the discrete-event controller driven by an LVQ model; "
        "exit code 0 on success, 1 on a failed insertion.",
    )
    p.add_argument("--model", required=True, type=Path, help="model file (from `liveline train`)")
    p.add_argument("--line", required=True, help="line name or line-type JSON file")
    p.add_argument("--condition", required=True, help="paper condition 1, 2, 3 or a condition JSON file")
    p.add_argument("--seed", type=seed, default=0, help="episode seed (default 0)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    _add_controller_options(p)
    p.set_defaults(func=_insert, interrupted=_NOTHING_WRITTEN)


def _register_paper(sub: argparse._SubParsersAction[argparse.ArgumentParser], workers: int) -> None:
    p = sub.add_parser(
        "paper",
        help="reproduce the paper end to end (table + figures)",
        description="Probe line A and B, train LVQ with and without fuzzy virtual data, insert in "
        "conditions 1-3 over N seeds, and compare with the paper's outcomes. Every recorded probe case and "
        "finished insertion is kept in OUT/cache: the same command run again after an interrupt resumes.",
    )
    p.add_argument("--seeds", type=positive_int, default=10, help="insertions per condition and row (default 10)")
    p.add_argument(
        "--out", type=Path, default=Path("paper-out"), help="output and resume-cache directory (default paper-out)"
    )
    p.add_argument("--workers", type=positive_int, default=workers, help=f"processes (default {workers})")
    p.add_argument("--line-a", default="A", help="probed line (default A)")
    p.add_argument("--line-b", default="B", help="unseen line (default B)")
    p.add_argument(
        "--condition", action="append", help="initial condition 1, 2, 3 or a JSON file (repeat; default 1, 2 and 3)"
    )
    p.add_argument("--seed", type=seed, default=0, help="probe / training seed (default 0)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    _add_controller_options(p)
    p.set_defaults(
        func=_paper,
        interrupted="no report written; the finished probe cases and insertions are in {out}/cache "
        "and the same command resumes",
    )


def _register_sweep(sub: argparse._SubParsersAction[argparse.ArgumentParser], workers: int) -> None:
    p = sub.add_parser(
        "sweep",
        help="success rate of a model over a grid of initial conditions",
        description="Insert a line with a trained model from every combination of the given x "
        "offsets, z offsets and sleeve rolls, N seeds each (seed 0 exact, the others jittered), "
        "optionally next to the uncorrected straight push; writes sweep.json, sweep.md and a "
        "PNG of success against the varied axis (or a heatmap for two axes). Every finished insertion "
        f"is kept in OUT/{_SWEEP_LOG}: the same command run again after an interrupt resumes.",
    )
    p.add_argument("--model", required=True, type=Path, help="model file (from `liveline train`)")
    p.add_argument("--line", required=True, help="line name or line-type JSON file")
    p.add_argument(
        "--x-offset-mm", type=float, nargs="+", default=[0.0], help="lateral tip offsets to try, mm (default 0)"
    )
    p.add_argument(
        "--z-offset-mm", type=float, nargs="+", default=[0.0], help="vertical tip offsets to try, mm (default 0)"
    )
    p.add_argument("--roll-deg", type=float, nargs="+", default=[0.0], help="sleeve rolls to try, deg (default 0)")
    p.add_argument("--seeds", type=positive_int, default=5, help="insertions per grid point (default 5)")
    p.add_argument("--baseline", action="store_true", help="also run the straight push without corrections")
    p.add_argument("--jitter-mm", type=float, default=0.5, help="start-pose jitter of seeds > 0, ± mm (default 0.5)")
    p.add_argument("--jitter-deg", type=float, default=0.5, help="start-roll jitter of seeds > 0, ± deg (default 0.5)")
    p.add_argument(
        "--out", type=Path, default=Path("sweep-out"), help="output and resume-log directory (default sweep-out)"
    )
    p.add_argument("--workers", type=positive_int, default=workers, help=f"processes (default {workers})")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    _add_controller_options(p)
    p.set_defaults(
        func=_sweep,
        interrupted=f"no report written; the finished insertions are in {{out}}/{_SWEEP_LOG} and the same command resumes",
    )


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the experiment commands (probe, generate, train, insert, paper, sweep) to ``sub``."""
    workers = default_workers()
    _register_probe(sub, workers)
    _register_generate(sub)
    _register_train(sub)
    _register_insert(sub)
    _register_paper(sub, workers)
    _register_sweep(sub, workers)

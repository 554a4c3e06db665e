"""Reproduce the paper end to end in simulation: probe → LVQ → insertion, with and without fuzzy data.

Rows (each over ``seeds`` insertions per condition):

* (i)   LVQ trained on line A's probe, inserting A (paper Fig. 11: succeeds in conditions 1–3);
* (ii)  the same LVQ inserting B (paper Fig. 12: fails);
* (iii) LVQ trained on A's probe + fuzzy virtual data for B, inserting B (paper Fig. 15: succeeds);
* ablation: A's probe + A's probe rescaled to B's magnitude (no fuzzy inference), inserting B;
* oracle: LVQ trained on B's own probe, inserting B;
* baselines ``none-A`` / ``none-B``: the same controller with an all-zero correction table and the roll
  taken from it (a straight push, the sleeve held at the condition's roll) — the paper's premise is that
  this fails.

Nothing depends on line names or condition numbers: A and B are any two LineTypes, the conditions any
InitialConditions; every number is measured from the simulation and the learning. The paper's outcome
is printed beside each row and the ``agrees`` column says whether the simulation reproduced it.

A run keeps its finished work in ``out_dir/cache`` (every recorded probe case, every insertion), so the
same command after an interrupt resumes: the probes are not recorded again, the learning (deterministic,
seconds) is redone, and an insertion is looked up by what determines it (its arguments, the model's fitted
content, the code version), never by its position; the report is the one an uninterrupted run writes.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from learning.lvq import LVQClassifier
from learning.model_file import code_version, save_model
from server.workflows.case_store import CaseStore
from server.workflows.generation import generate_for_line, rescale_for_line
from server.workflows.insertion import NO_CORRECTION, STEP_DEFAULTS, insertion_task, straight_push_config
from server.workflows.parallel import run_tasks
from server.workflows.probe import ProbeResult, record_probes
from server.workflows.provenance import environment
from server.workflows.seeds import EPISODE_SEED_BASE, start_poses
from server.workflows.success import summarize
from server.workflows.task_log import TaskLog, task_key
from server.workflows.training import TrainResult, evaluate, train_model
from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS, InitialCondition
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
from sim.errors import InvalidParameterError
from sim.line_type import LineType
from sim.protocol import ProbeProtocol

#: Case shown as the Fig. 8 / Fig. 14 example (the paper shows class 7).
EXAMPLE_CASE = 7
#: Success-rate targets: what "succeeds" means for a row (a "fails" row agrees below 50 %).
SUCCESS_TARGET = {"i": 0.95, "iii": 0.90}
#: How each model's correction table is built (``sim.discrete_event.CorrectionTable``): the plain restoring
#: table, or the restoring rule in expectation over the model's validation confusion.
TABLE_MODES = ("restoring", "posterior")
#: How the report names each roll source of ``sim.discrete_event.ControllerConfig``.
ROLL_RULES = {
    "entrance_moment": "the moment about the sleeve entrance (x and z from the recognised class)",
    "class": "the recognised class's roll sign (the paper's literal rule)",
}
#: Trace decimation for the figure runs (1 kHz → 100 Hz).
FIGURE_TRACE_EVERY = 10


@dataclass(frozen=True)
class PaperRow:
    """One (experiment, condition) cell of the table."""

    experiment: str
    label: str
    model: str
    line: str
    condition: str
    n: int
    successes: int
    success_rate: float
    mean_insertion_time_s: float | None
    max_force_N: float
    events: dict[str, int]
    paper_outcome: str
    agrees: bool | None

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class PaperReport:
    """Table rows, model metrics, figure paths and timings of one ``run_paper``."""

    rows: list[PaperRow]
    models: dict[str, dict[str, Any]]
    audit: dict[str, Any]
    figures: dict[str, str] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "rows": [r.to_dict() for r in self.rows],
            "models": self.models,
            "audit": self.audit,
            "figures": self.figures,
            "timings_s": self.timings_s,
            "settings": self.settings,
        }

    def markdown(self) -> str:
        """A readable report: table, classifier accuracies, label audit, disagreements with the paper."""
        roll = ROLL_RULES.get(self.settings.get("controller", {}).get("roll_source"))
        parts = ["# Paper reproduction (simulation)", ""]
        if roll:
            parts += [f"Sleeve roll corrections from {roll}; the `none` rows correct nothing.", ""]
        parts += [
            self.table_text(),
            "",
            "## Classifiers",
            "",
            "| model | validation acc. | on probe A | on probe B | samples | flagged left out |",
            "|---|---|---|---|---|---|",
        ]
        for name, info in self.models.items():
            parts.append(
                f"| {name} | {100 * info['validation_accuracy']:.1f} % | "
                f"{100 * info['accuracy_on_A_probe']:.1f} % | {100 * info['accuracy_on_B_probe']:.1f} % | "
                f"{info['n_samples']} | {info['n_excluded_flagged']} |"
            )
        parts += ["", "## Label audit", ""]
        for line, audit in self.audit.items():
            parts.append(
                f"- probe {line}: {audit['n_flagged']} of {audit['n_samples']} samples flagged; "
                f"takes ended by {audit['take_ends']}"
            )
        wrong = [r for r in self.rows if r.agrees is False]
        parts += ["", "## Where the simulation disagrees with the paper", ""]
        parts += [
            f"- {r.experiment} ({r.label}), condition {r.condition}: {r.successes}/{r.n} succeeded, events "
            f"{r.events}; paper: {r.paper_outcome}"
            for r in wrong
        ] or ["- nowhere"]
        parts += ["", "Timings (s): " + ", ".join(f"{k} {v:.0f}" for k, v in self.timings_s.items()), ""]
        return "\n".join(parts)

    def table_text(self) -> str:
        """The result table as Markdown."""
        head = (
            "| exp | model | line | cond | success | mean time s | max abs F N | events | paper | agrees |\n"
            "|---|---|---|---|---|---|---|---|---|---|"
        )
        lines = [head]
        for r in self.rows:
            t = "—" if r.mean_insertion_time_s is None else f"{r.mean_insertion_time_s:.2f}"
            ev = ", ".join(f"{k} {v}" for k, v in sorted(r.events.items()))
            agree = "—" if r.agrees is None else ("yes" if r.agrees else "NO")
            lines.append(
                f"| {r.experiment} | {r.model} | {r.line} | {r.condition} | {r.successes}/{r.n} "
                f"({100 * r.success_rate:.0f} %) | {t} | {r.max_force_N:.1f} | {ev} | "
                f"{r.paper_outcome} | {agree} |"
            )
        return "\n".join(lines)


def _model_identity(model: LVQClassifier) -> str:
    """Digest of what a fitted model is (its parameters and every fitted attribute, arrays by content): the
    same after retraining on the same data, unlike its file (which records when it was written)."""
    fitted: dict[str, Any] = {}
    for name, value in sorted(vars(model).items()):
        if name.endswith("_") and not name.startswith("_"):
            array = np.ascontiguousarray(value)
            fitted[name] = [str(array.dtype), list(array.shape), hashlib.sha256(array.tobytes()).hexdigest()]
    return task_key(_model_identity, {"params": model.get_params(), "fitted": fitted})


def _model_payload(model: LVQClassifier, directory: Path, name: str, metrics: dict[str, Any]) -> tuple[bytes, str]:
    path = save_model(model, directory / name, metrics={"accuracy": metrics.get("accuracy")})
    npz = Path(path)
    return npz.read_bytes(), npz.with_suffix(".json").read_text(encoding="utf-8")


def _shown_model(experiment: str, model_name: str) -> str:
    """The model column: a no-correction row still classifies (its timeline shows the classes) but ignores them."""
    return f"none ({model_name} ignored)" if experiment.startswith("none") else model_name


def _agrees(experiment: str, rate: float) -> bool | None:
    if experiment in SUCCESS_TARGET:
        return rate >= SUCCESS_TARGET[experiment]
    if experiment == "ii" or experiment.startswith("none"):
        return rate < 0.5
    return None


@dataclass(frozen=True)
class _Experiment:
    """One row group of the table: which model inserts which line, and what the paper reports."""

    key: str
    label: str
    model_name: str
    line: LineType
    paper_outcome: str


#: ``(experiment, condition index, seed)`` → the insertion result of that cell and seed.
_InsertionResults = dict[tuple[str, int, int], dict[str, Any]]


def _experiments(a: LineType, b: LineType) -> list[_Experiment]:
    return [
        _Experiment("none-A", "no corrections (straight push) → insert A", "LVQ(A)", a, "— (premise: fails)"),
        _Experiment("none-B", "no corrections (straight push) → insert B", "LVQ(A)", b, "— (premise: fails)"),
        _Experiment("i", "A probe → LVQ → insert A", "LVQ(A)", a, "succeeds (Fig. 11)"),
        _Experiment("ii", "same LVQ → insert B", "LVQ(A)", b, "fails (Fig. 12)"),
        _Experiment("iii", "A + fuzzy virtual B → LVQ → insert B", "LVQ(A+fuzzy B)", b, "succeeds (Fig. 15)"),
        _Experiment("abl", "A + A rescaled to B (no fuzzy) → insert B", "LVQ(A+rescaled A)", b, "— (not in paper)"),
        _Experiment("oracle", "B's own probe → LVQ → insert B", "LVQ(B oracle)", b, "— (not in paper)"),
    ]


def _resolve_conditions(
    conditions: Sequence[InitialCondition] | None, condition_names: Sequence[str] | None
) -> tuple[list[InitialCondition], list[str]]:
    """The conditions (default: the paper's, in key order) and one name each; raises InvalidParameterError."""
    conds = list(conditions) if conditions is not None else [PAPER_CONDITIONS[k] for k in sorted(PAPER_CONDITIONS)]
    if condition_names is not None:
        cond_names = [str(n) for n in condition_names]
    elif conditions is None:
        cond_names = [str(k) for k in sorted(PAPER_CONDITIONS)]
    else:
        cond_names = [f"c{i + 1}" for i in range(len(conds))]
    if len(cond_names) != len(conds):
        raise InvalidParameterError(
            "condition_names", f"{len(cond_names)} names for {len(conds)} conditions", allowed="one name per condition"
        )
    return conds, cond_names


@dataclass(frozen=True)
class _Learned:
    """The learning step's output: the fitted models (by table name) and their reported metrics."""

    trained: dict[str, TrainResult]
    models_info: dict[str, dict[str, Any]]


def _learn(
    probe_a: ProbeResult, probe_b: ProbeResult, b: LineType, data_dir: Path, *, n_virtual: int, seed: int
) -> _Learned:
    """Generate B's virtual and rescaled data, train the four models, and save datasets and models in ``data_dir``."""
    # A class the short or weak probe cannot express is left to A's measured samples (and reported).
    virtual_b = generate_for_line(probe_a.dataset, b, n_samples=n_virtual, seed=seed, require_all_classes=False)
    rescaled_b = rescale_for_line(probe_a.dataset, b)
    trained = {
        "LVQ(A)": train_model([probe_a.dataset], seed=seed),
        "LVQ(A+fuzzy B)": train_model([probe_a.dataset, virtual_b], seed=seed),
        "LVQ(A+rescaled A)": train_model([probe_a.dataset, rescaled_b], seed=seed),
        "LVQ(B oracle)": train_model([probe_b.dataset], seed=seed),
    }
    data_dir.mkdir(exist_ok=True)
    for name, dataset in (
        ("probe_A", probe_a.dataset),
        ("probe_B", probe_b.dataset),
        ("virtual_B", virtual_b),
        ("rescaled_B", rescaled_b),
    ):
        dataset.save(data_dir / name)
    for i, (name, r) in enumerate(trained.items()):
        save_model(
            r.model,
            data_dir / f"model_{i}",
            metrics={k: r.metrics[k] for k in ("accuracy", "train_accuracy", "n_samples", "confusion")},
            provenance={"name": name, "seed": seed},
        )
    models_info = {
        name: {
            "validation_accuracy": r.metrics["accuracy"],
            "train_accuracy": r.metrics["train_accuracy"],
            "n_samples": r.metrics["n_samples"],
            "n_excluded_flagged": r.metrics["n_excluded_flagged"],
            "accuracy_on_A_probe": evaluate(r.model, probe_a.dataset)["accuracy"],
            "accuracy_on_B_probe": evaluate(r.model, probe_b.dataset)["accuracy"],
        }
        for name, r in trained.items()
    }
    models_info["LVQ(A+fuzzy B)"]["fuzzy_scale"] = virtual_b.meta["scale"]
    models_info["LVQ(A+fuzzy B)"]["fuzzy_classes_missing"] = virtual_b.meta["classes_missing"]
    return _Learned(trained=trained, models_info=models_info)


def _correction_tables(
    trained: dict[str, TrainResult], table: CorrectionTable | None, table_mode: str, steps: dict[str, float]
) -> dict[str, CorrectionTable]:
    """Each model's correction table: ``table`` if given, else built by ``table_mode`` from ``steps``."""

    def table_for(model_name: str) -> CorrectionTable:
        if table is not None:
            return table
        if table_mode == "posterior":
            return CorrectionTable.from_confusion(np.asarray(trained[model_name].metrics["confusion"]), **steps)
        return CorrectionTable.restoring(**steps)

    return {name: table_for(name) for name in trained}


def _insert(
    experiments: Sequence[_Experiment],
    trained: dict[str, TrainResult],
    tables: dict[str, CorrectionTable],
    starts: Sequence[Sequence[InitialCondition]],
    *,
    seeds: int,
    config: ControllerConfig,
    figures: bool,
    workers: int,
    progress: bool,
    log: TaskLog,
) -> _InsertionResults:
    """Run every (experiment, condition, seed) insertion on ``workers`` processes, those not in ``log`` (module
    docstring); seed 0 keeps a trace for figures."""
    with tempfile.TemporaryDirectory() as tmp:
        payloads = {
            name: _model_payload(r.model, Path(tmp), f"m{i}", r.metrics) for i, (name, r) in enumerate(trained.items())
        }
        identities = {name: _model_identity(r.model) for name, r in trained.items()}
        tasks: list[dict[str, Any]] = []
        log_keys: list[str] = []
        keys: list[tuple[str, int, int]] = []
        straight_config = straight_push_config(config)
        for exp in experiments:
            straight = exp.key.startswith("none")
            for ci in range(len(starts)):
                for s in range(seeds):
                    npz, manifest = payloads[exp.model_name]
                    tasks.append(
                        {
                            "model_npz": npz,
                            "model_manifest": manifest,
                            "line": exp.line.to_dict(),
                            "condition": starts[ci][s].to_dict(),
                            "seed": EPISODE_SEED_BASE + s,
                            "config": (straight_config if straight else config).to_dict(),
                            "table": (NO_CORRECTION if straight else tables[exp.model_name]).to_dict(),
                            "trace_every": FIGURE_TRACE_EVERY if (figures and s == 0) else 0,
                        }
                    )
                    keys.append((exp.key, ci, s))
                    what = dict(tasks[-1], model_npz=identities[exp.model_name], model_manifest=None)
                    log_keys.append(task_key(insertion_task, dict(what, code_version=code_version())))
        results = run_tasks(
            insertion_task, tasks, workers=workers, progress=progress, desc="insertions", store=log, keys=log_keys
        )
    return dict(zip(keys, results, strict=True))


def _table_rows(
    experiments: Sequence[_Experiment], by_key: _InsertionResults, cond_names: Sequence[str], seeds: int
) -> list[PaperRow]:
    """One row per (experiment, condition), summarising its ``seeds`` insertions."""
    rows: list[PaperRow] = []
    for exp in experiments:
        for ci, name in enumerate(cond_names):
            cell = summarize([by_key[(exp.key, ci, s)] for s in range(seeds)])
            rows.append(
                PaperRow(
                    experiment=exp.key,
                    label=exp.label,
                    model=_shown_model(exp.key, exp.model_name),
                    line=exp.line.name,
                    condition=name,
                    n=cell.n,
                    successes=cell.successes,
                    success_rate=cell.success_rate,
                    mean_insertion_time_s=cell.mean_insertion_time_s,
                    max_force_N=cell.max_force_N,
                    events=cell.events,
                    paper_outcome=exp.paper_outcome,
                    agrees=_agrees(exp.key, cell.success_rate),
                )
            )
    return rows


def _plot_figures(
    out: Path,
    probe_a: ProbeResult,
    experiments: Sequence[_Experiment],
    trained: dict[str, TrainResult],
    by_key: _InsertionResults,
    cond_names: Sequence[str],
) -> dict[str, str]:
    """Write the paper's figures (probe case, seed-0 insertions per row, membership, confusions); name → path."""
    from server.workflows import figures as figs

    paths: dict[str, str] = {}
    example = next(r for r in probe_a.recordings if r.case == EXAMPLE_CASE)
    paths["fig8_probe_case"] = str(figs.plot_probe_case(example, out / "fig8_probe_case7.png"))
    paths["fig8_all_cases"] = str(figs.plot_probe_summary(probe_a.dataset, out / "fig8_all_cases.png"))
    for key, fig_name in (
        ("i", "fig11_A_on_A"),
        ("ii", "fig12_A_model_on_B"),
        ("iii", "fig15_fuzzy_on_B"),
        ("abl", "ablation_rescaled_on_B"),
        ("oracle", "oracle_B_on_B"),
    ):
        runs = [by_key[(key, ci, 0)] for ci in range(len(cond_names))]
        title = next(e.label for e in experiments if e.key == key)
        paths[fig_name] = str(figs.plot_insertions(runs, cond_names, out / f"{fig_name}.png", title=title))
    paths["fig14_membership"] = str(
        figs.plot_membership(probe_a.dataset, out / "fig14_membership_case7.png", label=EXAMPLE_CASE)
    )
    for name, r in trained.items():
        slug = name.replace("(", "_").replace(")", "").replace("+", "_").replace(" ", "_")
        paths[f"confusion_{slug}"] = str(
            figs.plot_confusion(
                r.metrics["confusion"],
                out / f"confusion_{slug}.png",
                title=f"{name}: validation accuracy {100 * r.metrics['accuracy']:.1f} %",
            )
        )
    return paths


def run_paper(
    *,
    seeds: int = 10,
    out_dir: str | os.PathLike[str] = "paper-out",
    workers: int = 2,
    progress: bool = True,
    line_a: str | LineType = "A",
    line_b: str | LineType = "B",
    conditions: Sequence[InitialCondition] | None = None,
    condition_names: Sequence[str] | None = None,
    probe_seed: int = 0,
    protocol: ProbeProtocol | None = None,
    config: ControllerConfig | None = None,
    table: CorrectionTable | None = None,
    table_mode: str = "restoring",
    steps: dict[str, float] | None = None,
    n_virtual: int = 5400,
    figures: bool = True,
    jitter_offset_mm: float = 0.5,
    jitter_roll_deg: float = 0.5,
) -> PaperReport:
    """Run (or resume) the whole reproduction; writes ``paper.json``, ``table.md``, PNG figures, (in ``data/``)
    the datasets and models and (in ``cache/``) the finished probe cases and insertions into ``out_dir``.

    Steps: probe A and B, learn (virtual data and four models), insert (every row × condition × seed),
    figures. Raises InvalidParameterError for ``condition_names`` of the wrong length, an unknown ``table_mode``
    or ``steps`` the correction table refuses, all before the probes start.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    a = line_a if isinstance(line_a, LineType) else get_line(line_a)
    b = line_b if isinstance(line_b, LineType) else get_line(line_b)
    conds, cond_names = _resolve_conditions(conditions, condition_names)
    protocol = protocol or ProbeProtocol()
    config = config or ControllerConfig()
    if table_mode not in TABLE_MODES:
        raise InvalidParameterError("table_mode", f"{table_mode!r} is not a mode", allowed=", ".join(TABLE_MODES))
    steps = dict(STEP_DEFAULTS if steps is None else steps)
    if table is None:
        # The tables are built after both probes and the training; fail on their steps now, not minutes later.
        # A posterior row mixes restoring rows (weights summing to 1), so this bounds both table modes.
        CorrectionTable.restoring(**steps)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()

    probe_a, probe_b = record_probes(
        [(a, probe_seed, (EXAMPLE_CASE,)), (b, probe_seed + 1, ())],
        protocol=protocol,
        progress=progress,
        workers=workers,
        store=CaseStore(out / "cache" / "probe-cases"),
    )
    timings["probe"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    learned = _learn(probe_a, probe_b, b, out / "data", n_virtual=n_virtual, seed=probe_seed)
    timings["learning"] = time.perf_counter() - t1

    tables = _correction_tables(learned.trained, table, table_mode, steps)
    experiments = _experiments(a, b)
    t2 = time.perf_counter()
    # Seed s starts every row from the same jittered pose (paired comparison); seed 0 is the exact condition.
    starts = start_poses(conds, range(seeds), key=probe_seed, offset_mm=jitter_offset_mm, roll_deg=jitter_roll_deg)
    by_key = _insert(
        experiments,
        learned.trained,
        tables,
        starts,
        seeds=seeds,
        config=config,
        figures=figures,
        workers=workers,
        progress=progress,
        log=TaskLog(out / "cache" / "insertions.jsonl"),
    )
    timings["insertions"] = time.perf_counter() - t2

    report = PaperReport(
        rows=_table_rows(experiments, by_key, cond_names, seeds),
        models=learned.models_info,
        audit={"A": probe_a.audit, "B": probe_b.audit},
        timings_s=timings,
        settings={
            "seeds": seeds,
            "workers": workers,
            "probe_seed": probe_seed,
            "line_a": a.to_dict(),
            "line_b": b.to_dict(),
            "conditions": {n: c.to_dict() for n, c in zip(cond_names, conds, strict=True)},
            "protocol": protocol.to_dict(),
            "controller": config.to_dict(),
            "table_mode": "given" if table is not None else table_mode,
            "steps": steps,
            "correction_tables": {k: t.to_dict() for k, t in tables.items()},
            "n_virtual": n_virtual,
            "jitter": {"offset_mm": jitter_offset_mm, "roll_deg": jitter_roll_deg},
            "environment": environment(),
        },
    )
    if figures:
        t3 = time.perf_counter()
        report.figures.update(_plot_figures(out, probe_a, experiments, learned.trained, by_key, cond_names))
        timings["figures"] = time.perf_counter() - t3
    timings["total"] = time.perf_counter() - t0
    (out / "table.md").write_text(report.table_text() + "\n", encoding="utf-8")
    (out / "REPORT.md").write_text(report.markdown(), encoding="utf-8")
    _write_json(out / "paper.json", report.to_dict())
    return report


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=_jsonable), encoding="utf-8")
    os.replace(tmp, path)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    raise TypeError(f"not JSON-able: {type(value).__name__}")

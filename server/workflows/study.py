"""The line-kind transfer study: one probed source line, every target line, four models.

For each target line type the study measures insertion success over the initial conditions and jittered
seeds for four classifiers (the paper's transfer claim, Figs. 11, 12 and 15):

* ``source`` — the LVQ trained on the source line's probe alone;
* ``fuzzy`` — the source probe plus fuzzy virtual data generated for the target;
* ``rescaled`` — the source probe plus the source probe rescaled to the target's magnitude (no fuzzy rules);
* ``oracle`` — the LVQ trained on the target's own probe.

Beside the success rates it reports each model's per-axis accuracy (x push, z push, roll sign) on the target's
real probe. Every probe, and every finished (target, model, condition) cell, is written to ``out_dir`` as soon
as it exists, so an interrupted study resumes without redoing them; a cache entry is keyed by everything that
determines it (line parameters, seeds, protocol, controller), never by a line's name alone.

Fan-out is injected: ``map_tasks(fn, tasks)`` runs ``fn(**kwargs)`` for every ``task_id → kwargs`` and yields
``(task_id, result)`` as each finishes (a Dask or thread executor's ``map``, or the in-process default).
The driver trains a target's models as soon as its probe (and the source's) has arrived, while the workers
still record the other probes. One insertion task runs every model that still needs one start (target,
jittered condition, seed): the four models then share one built and settled episode, which each run restores
(:meth:`sim.episode.Episode.reset`, bit-identical to a fresh episode) instead of building and settling again.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from learning.dataset import Dataset
from learning.metrics import axis_accuracy
from learning.model_file import save_model
from server.workflows.generation import generate_for_line, rescale_for_line
from server.workflows.insertion import insertions_from_one_start
from server.workflows.probe import record_case, recordings_to_dataset
from server.workflows.provenance import environment
from server.workflows.seeds import EPISODE_SEED_BASE, start_poses
from server.workflows.success import SuccessSummary, summarize
from server.workflows.task_log import TaskLog
from server.workflows.training import train_model
from sim.conditions import PAPER_CONDITIONS, InitialCondition
from sim.contact_state import N_CLASSES
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
from sim.errors import InvalidParameterError
from sim.line_type import LineType
from sim.protocol import ProbeProtocol

#: The four classifiers of the study, in table order, with what each is trained on.
MODEL_KINDS = {
    "source": "source probe only",
    "fuzzy": "source probe + fuzzy virtual data for the target",
    "rescaled": "source probe + source probe rescaled to the target",
    "oracle": "the target's own probe",
}
#: Per-axis accuracy columns (``learning.metrics.axis_accuracy``): sign of the x push, z push and sleeve roll.
AXES = ("x", "z", "roll")
#: Largest number of insertions one study may run (targets × models × conditions × seeds).
MAX_INSERTIONS = 20_000
MapTasks = Callable[[Callable[..., Any], Mapping[str, Mapping[str, Any]]], Iterator[tuple[str, Any]]]
ProgressHook = Callable[[str, int, int], None]


def in_process_map(fn: Callable[..., Any], tasks: Mapping[str, Mapping[str, Any]]) -> Iterator[tuple[str, Any]]:
    """The default ``map_tasks``: every task in this process, in order."""
    for task_id, kwargs in tasks.items():
        yield task_id, fn(**kwargs)


def stiffness_ratio(target: LineType, source: LineType) -> float:
    """Bending stiffness EI of ``target`` over that of ``source`` (the table's sort key)."""
    return target.bending_stiffness_Nm2 / source.bending_stiffness_Nm2


@dataclass(frozen=True)
class StudyCell:
    """Success of one model on one target in one condition (over the study's seeds)."""

    target: str
    model: str
    condition: str
    summary: SuccessSummary

    def to_dict(self) -> dict[str, Any]:
        return {"target": self.target, "model": self.model, "condition": self.condition, **self.summary.to_dict()}


@dataclass
class StudyReport:
    """The study's cells, the models' per-axis accuracies and the settings that produced them."""

    source: str
    targets: list[dict[str, Any]]
    conditions: list[str]
    seeds: int
    cells: list[StudyCell]
    accuracy: dict[str, dict[str, dict[str, float]]]
    models: list[str] = field(default_factory=lambda: list(MODEL_KINDS))
    settings: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, str] = field(default_factory=dict)

    def cell(self, target: str, model: str, condition: str) -> StudyCell:
        for c in self.cells:
            if (c.target, c.model, c.condition) == (target, model, condition):
                return c
        raise KeyError((target, model, condition))

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "targets": self.targets,
            "conditions": self.conditions,
            "seeds": self.seeds,
            "cells": [c.to_dict() for c in self.cells],
            "accuracy": self.accuracy,
            "models": self.models,
            "settings": self.settings,
            "figures": self.figures,
        }

    def markdown(self) -> str:
        """Targets sorted by stiffness ratio; per model the successes per condition and x/z/roll accuracy."""
        conds = "/".join(self.conditions)
        head = ["target", "EI ratio"] + [f"{m} ({conds})" for m in self.models]
        head += [f"{m} acc. x/z/roll %" for m in self.models]
        lines = [
            f"Source line {self.source}; success over {self.seeds} seeds per condition ({conds}).",
            "",
            "| " + " | ".join(head) + " |",
            "|" + "---|" * len(head),
        ]
        for t in self.targets:
            name = t["name"]
            row = [name, f"{t['stiffness_ratio']:.2f}"]
            for m in self.models:
                row.append(" ".join(f"{self.cell(name, m, c).summary.successes}/{self.seeds}" for c in self.conditions))
            for m in self.models:
                acc = self.accuracy[name][m]
                row.append("/".join(f"{100 * acc[a]:.0f}" for a in AXES))
            lines.append("| " + " | ".join(row) + " |")
        totals = {
            m: (
                sum(c.summary.successes for c in self.cells if c.model == m),
                sum(c.summary.n for c in self.cells if c.model == m),
            )
            for m in self.models
        }
        lines += ["", "Totals: " + ", ".join(f"{m} {s}/{n}" for m, (s, n) in totals.items())]
        return "\n".join(lines)


def _digest(data: Any) -> str:
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _record_case_task(*, line: dict[str, Any], case: int, seed: int, protocol: dict[str, Any]) -> Any:
    """Worker: one scripted probe case of ``line`` (plain data in, a CaseRecording out)."""
    return record_case(LineType.from_dict(line), case, seed=seed, protocol=ProbeProtocol.from_dict(protocol))


#: Per-insertion fields a study cell keeps (from :meth:`~server.workflows.insertion.InsertionResult.summary`).
RUN_FIELDS = ("success", "event", "insertion_time_s", "max_force_N")


def _insert_start_task(**kwargs: Any) -> list[dict[str, Any]]:
    """Worker: :func:`~server.workflows.insertion.insertions_from_one_start`, keeping the :data:`RUN_FIELDS`."""
    return [{name: run[name] for name in RUN_FIELDS} for run in insertions_from_one_start(**kwargs)]


class _Cache:
    """Probes (``probe-<key>.npz``) and finished cells (the :class:`TaskLog` ``cells.jsonl``) in a folder."""

    def __init__(self, root: Path) -> None:
        self.root = root
        root.mkdir(parents=True, exist_ok=True)
        self.cells_log = TaskLog(root / "cells.jsonl")

    def probe_path(self, key: str) -> Path:
        return self.root / f"probe-{key}"

    def load_probe(self, key: str) -> Dataset | None:
        path = self.probe_path(key).with_suffix(".npz")
        return Dataset.load(path) if path.exists() else None


def check_study_grid(seeds: int, targets: Sequence[LineType], conditions: Sequence[InitialCondition]) -> None:
    """Raise :class:`~sim.errors.InvalidParameterError` (field ``seeds``, ``targets`` or ``conditions``) unless
    the grid is non-empty, its target names are distinct and it holds at most :data:`MAX_INSERTIONS`."""
    if not isinstance(seeds, int) or seeds < 1:
        raise InvalidParameterError("seeds", f"{seeds!r} is not a positive integer", allowed=">= 1")
    if not targets:
        raise InvalidParameterError("targets", "is empty", allowed="at least one line type")
    names = [t.name for t in targets]
    if len(set(names)) != len(names):
        raise InvalidParameterError("targets", f"names repeat: {names}", allowed="distinct line-type names")
    if not conditions:
        raise InvalidParameterError("conditions", "is empty", allowed="at least one initial condition")
    total = len(targets) * len(MODEL_KINDS) * len(conditions) * seeds
    if total > MAX_INSERTIONS:
        raise InvalidParameterError(
            "seeds",
            f"{total} insertions are too many",
            allowed=f"targets × 4 models × conditions × seeds ≤ {MAX_INSERTIONS}",
        )


def run_study(
    source: LineType,
    targets: Sequence[LineType],
    *,
    out_dir: str | os.PathLike[str],
    seeds: int = 10,
    conditions: Sequence[InitialCondition] | None = None,
    condition_names: Sequence[str] | None = None,
    probe_seed: int = 0,
    protocol: ProbeProtocol | None = None,
    config: ControllerConfig | None = None,
    table: CorrectionTable | None = None,
    jitter_offset_mm: float = 0.5,
    jitter_roll_deg: float = 0.5,
    map_tasks: MapTasks = in_process_map,
    on_progress: ProgressHook | None = None,
    figure: bool = True,
) -> StudyReport:
    """Run (or resume) the study into ``out_dir``: ``cache/``, ``study.json``, ``study.md``, ``study.png``.

    ``on_progress(stage, done, total)`` is called as probes and insertions finish (stage "probe" or "insert").
    Raises :class:`~sim.errors.InvalidParameterError` naming the bad argument.
    """
    conds = list(conditions) if conditions is not None else [PAPER_CONDITIONS[k] for k in sorted(PAPER_CONDITIONS)]
    names = [str(n) for n in condition_names] if condition_names else [str(i + 1) for i in range(len(conds))]
    if len(names) != len(conds):
        raise InvalidParameterError("condition_names", f"{len(names)} for {len(conds)} conditions", allowed="one each")
    check_study_grid(seeds, targets, conds)
    protocol = protocol or ProbeProtocol()
    config = config or ControllerConfig()
    table = table or CorrectionTable.restoring()
    out = Path(out_dir)
    cache = _Cache(out / "cache")
    progress = on_progress or (lambda stage, done, total: None)

    lines = {source.name: source, **{t.name: t for t in targets}}
    probe_seeds = {name: probe_seed if name == source.name else probe_seed + 1 for name in lines}
    if source.name in {t.name for t in targets}:
        # A target equal to the source still gets its own, independent probe for its oracle.
        lines[f"{source.name} (own probe)"] = source
        probe_seeds[f"{source.name} (own probe)"] = probe_seed + 1
    trainer = _Trainer(source, targets, probe_seed)
    _probe_all(lines, probe_seeds, protocol, cache, map_tasks, progress, on_probe=trainer.add_probe)
    models = trainer.models()
    accuracy = {t.name: trainer.accuracy[t.name] for t in targets}

    starts = start_poses(conds, range(seeds), key=probe_seed, offset_mm=jitter_offset_mm, roll_deg=jitter_roll_deg)
    cells = _insert_all(
        targets, names, starts, models, config, table, cache, map_tasks, progress,
        settings_key=_digest([protocol.to_dict(), config.to_dict(), table.to_dict(), probe_seed, probe_seeds,
                              jitter_offset_mm, jitter_roll_deg]),
    )  # fmt: skip
    report = StudyReport(
        source=source.name,
        targets=sorted(
            ({"name": t.name, "stiffness_ratio": stiffness_ratio(t, source), "line": t.to_dict()} for t in targets),
            key=lambda d: d["stiffness_ratio"],
        ),
        conditions=names,
        seeds=seeds,
        cells=cells,
        accuracy=accuracy,
        settings={
            "probe_seed": probe_seed,
            "protocol": protocol.to_dict(),
            "controller": config.to_dict(),
            "table": table.to_dict(),
            "conditions": {n: c.to_dict() for n, c in zip(names, conds, strict=True)},
            "jitter": {"offset_mm": jitter_offset_mm, "roll_deg": jitter_roll_deg},
            "environment": environment(),  # not in the cache keys: it tells runs apart, it does not define them
        },
    )
    if figure:
        from server.workflows.figures import plot_study

        report.figures["heatmap"] = str(plot_study(report, out / "study.png"))
    _write_text(out / "study.json", json.dumps(report.to_dict(), indent=2, default=float))
    _write_text(out / "study.md", report.markdown() + "\n")
    return report


class _Trainer:
    """The study's models, each trained as soon as the probes it needs have arrived (see :meth:`add_probe`).

    Line names are those of :func:`run_study`'s ``lines``: a target equal to the source has its own probe under
    ``"<name> (own probe)"``. Every model is trained with ``seed`` (deterministic whatever the arrival order).
    """

    def __init__(self, source: LineType, targets: Sequence[LineType], seed: int) -> None:
        self.source = source
        self.targets = list(targets)
        self.seed = seed
        self.probes: dict[str, Dataset] = {}
        self.source_model: Any = None
        self.trained: dict[str, dict[str, Any]] = {}
        self.accuracy: dict[str, dict[str, dict[str, float]]] = {}

    def _own_probe_name(self, target: LineType) -> str:
        return f"{target.name} (own probe)" if target.name == self.source.name else target.name

    def add_probe(self, name: str, probe: Dataset) -> None:
        """Take a finished probe and train every model whose probes are now all there."""
        self.probes[name] = probe
        source_probe = self.probes.get(self.source.name)
        if source_probe is None:
            return
        if self.source_model is None:
            self.source_model = train_model([source_probe], seed=self.seed).model
        for t in self.targets:
            own = self.probes.get(self._own_probe_name(t))
            if own is None or t.name in self.trained:
                continue
            fuzzy = generate_for_line(source_probe, t, seed=self.seed, require_all_classes=False)
            models = {
                "source": self.source_model,
                "fuzzy": train_model([source_probe, fuzzy], seed=self.seed).model,
                "rescaled": train_model([source_probe, rescale_for_line(source_probe, t)], seed=self.seed).model,
                "oracle": train_model([own], seed=self.seed).model,
            }
            self.trained[t.name] = models
            keep = ~own.flagged
            self.accuracy[t.name] = {m: axis_accuracy(own.y[keep], models[m].predict(own.X[keep])) for m in MODEL_KINDS}

    def models(self) -> dict[tuple[str, str], Any]:
        """``(target name, model kind) → classifier`` for every target, in target and table order."""
        return {(t.name, m): self.trained[t.name][m] for t in self.targets for m in MODEL_KINDS}


def _probe_all(
    lines: Mapping[str, LineType],
    seeds: Mapping[str, int],
    protocol: ProbeProtocol,
    cache: _Cache,
    map_tasks: MapTasks,
    progress: ProgressHook,
    on_probe: Callable[[str, Dataset], None],
) -> None:
    """Every line's 18-case scripted probe, from the cache or recorded (all missing cases in one fan-out).

    ``on_probe(name, dataset)`` is called once per line as soon as its probe is loaded or complete, in the
    driver, while the workers go on with the other lines' cases.
    """
    keys = {name: _digest([line.to_dict(), seeds[name], protocol.to_dict()]) for name, line in lines.items()}
    probes = {name: ds for name in lines if (ds := cache.load_probe(keys[name])) is not None}
    for name, dataset in probes.items():
        on_probe(name, dataset)
    missing = [name for name in lines if name not in probes]
    case_of = {f"probe-{i}-{case}": (name, case) for i, name in enumerate(missing) for case in range(1, N_CLASSES + 1)}
    tasks = {
        task_id: {"line": lines[name].to_dict(), "case": case, "seed": seeds[name], "protocol": protocol.to_dict()}
        for task_id, (name, case) in case_of.items()
    }
    pending: dict[str, dict[int, Any]] = {name: {} for name in missing}
    total, done = len(lines) * N_CLASSES, (len(lines) - len(missing)) * N_CLASSES
    progress("probe", done, total)
    for task_id, recording in map_tasks(_record_case_task, tasks):
        name, case = case_of[task_id]
        pending[name][case] = recording
        done += 1
        progress("probe", done, total)
        if len(pending[name]) == N_CLASSES:
            by_case = pending.pop(name)
            recs = tuple(by_case[k] for k in range(1, N_CLASSES + 1))
            dataset = recordings_to_dataset(lines[name], recs, seed=seeds[name], protocol=protocol)
            dataset.save(cache.probe_path(keys[name]))
            on_probe(name, dataset)


def _insert_all(
    targets: Sequence[LineType],
    names: Sequence[str],
    starts: Sequence[Sequence[InitialCondition]],
    models: Mapping[tuple[str, str], Any],
    config: ControllerConfig,
    table: CorrectionTable,
    cache: _Cache,
    map_tasks: MapTasks,
    progress: ProgressHook,
    *,
    settings_key: str,
) -> list[StudyCell]:
    """Every (target, model, condition, seed) insertion not in the cache; a cell is stored once all seeds end.

    One task per start (target, condition, seed) runs the models whose cell is not cached yet.
    """
    seeds = len(starts[0])
    done = cache.cells_log.entries()
    cell_keys = {
        (t.name, m, c): _digest([settings_key, t.to_dict(), m, c, seeds, starts[ci][0].to_dict()])
        for t in targets
        for m in MODEL_KINDS
        for ci, c in enumerate(names)
    }
    results: dict[tuple[str, str, str], dict[int, dict[str, Any]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        payloads = {}
        for i, (key, model) in enumerate(models.items()):
            path = Path(save_model(model, Path(tmp) / f"m{i}"))
            payloads[key] = (path.read_bytes(), path.with_suffix(".json").read_text(encoding="utf-8"))
        tasks: dict[str, dict[str, Any]] = {}
        start_of: dict[str, tuple[str, list[str], str, int]] = {}
        for ti, t in enumerate(targets):
            for ci, c in enumerate(names):
                kinds = [m for m in MODEL_KINDS if cell_keys[(t.name, m, c)] not in done]
                for m in kinds:
                    results[(t.name, m, c)] = {}
                for s in range(seeds) if kinds else ():
                    # Plain ids: a Dask key must not depend on what a user put in a line name.
                    task_id = f"{ti}-{ci}-{s}"
                    start_of[task_id] = (t.name, kinds, c, s)
                    tasks[task_id] = {
                        "models": [payloads[(t.name, m)] for m in kinds],
                        "line": t.to_dict(),
                        "condition": starts[ci][s].to_dict(),
                        "seed": EPISODE_SEED_BASE + s,
                        "config": config.to_dict(),
                        "table": table.to_dict(),
                    }
        total = len(cell_keys) * seeds
        finished = total - sum(len(kinds) for _, kinds, _, _ in start_of.values())
        progress("insert", finished, total)
        for task_id, runs in map_tasks(_insert_start_task, tasks):
            target, kinds, cond, seed = start_of[task_id]
            for model_kind, run in zip(kinds, runs, strict=True):
                per_seed = results[(target, model_kind, cond)]
                per_seed[seed] = run
                finished += 1
                if len(per_seed) == seeds:
                    entry: dict[str, Any] = {
                        "key": cell_keys[(target, model_kind, cond)],
                        "runs": [per_seed[s] for s in range(seeds)],
                    }
                    cache.cells_log.append(entry)
                    done[entry["key"]] = entry
            progress("insert", finished, total)
    return [StudyCell(t, m, c, summarize(done[key]["runs"])) for (t, m, c), key in cell_keys.items()]


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)

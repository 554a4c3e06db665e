"""The one sweep spec: models × lines × conditions × seeds (× the straight-push row), validated once.

Both sweeps use it: the REST sweep job (``/api/sweeps``, exact conditions, episode seed = seed) and
``liveline sweep`` (one model and line over a condition grid, jittered starts, optional baseline row).
Every run has a deterministic task id ``<model id>/<line name>/<condition key>/s<seed>`` (``/none``
appended for the straight-push row; the condition key is a digest of its canonical JSON), so a resumed
sweep recognises the runs it already has.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from server.errors import Invalid
from server.workflows.insertion import NO_CORRECTION, straight_push_config
from server.workflows.seeds import MAX_SEED, start_pose
from sim.conditions import InitialCondition
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
from sim.line_type import LineType

#: Largest sweep (runs over every row) either sweep accepts.
MAX_SWEEP_RUNS = 5000
#: Rows of a sweep: the model's corrections, and the straight push (all-zero table) from the same poses.
ROWS = ("lvq", "none")
#: Largest start-pose jitter, mm and degrees.
MAX_JITTER = 5.0


@dataclass(frozen=True)
class SweepRun:
    """One row × model × line × condition × seed of the grid (plain JSON values).

    ``condition`` is the grid point, ``start`` the pose the run starts from (the grid point, or jittered),
    ``seed`` the seed index and ``episode_seed`` the seed of the insertion episode.
    """

    task_id: str
    row: str
    model_id: str
    line: dict[str, Any]
    condition: dict[str, Any]
    condition_key: str
    start: dict[str, Any]
    seed: int
    episode_seed: int


def condition_key(condition: Mapping[str, Any]) -> str:
    """A short deterministic key of ``condition``: sha1 of its canonical JSON, 10 hex digits."""
    canonical = json.dumps(dict(condition), sort_keys=True, separators=(",", ":"))
    return "c" + hashlib.sha1(canonical.encode()).hexdigest()[:10]


def task_id(model_id: str, line_name: str, condition: Mapping[str, Any], seed: int, row: str = "lvq") -> str:
    """The deterministic task id of one run."""
    base = f"{model_id}/{line_name}/{condition_key(condition)}/s{int(seed)}"
    return base if row == "lvq" else f"{base}/{row}"


def _non_empty(name: str, values: Sequence[Any]) -> list[Any]:
    if not isinstance(values, (list, tuple)) or not values:
        raise Invalid("must be a non-empty list", field=name, allowed="a non-empty list")
    return list(values)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: its lists canonicalised, its size checked against :data:`MAX_SWEEP_RUNS`.

    Attributes:
        model_ids: model ids (labels of the model payloads the caller supplies).
        lines: ``LineType`` dicts; conditions: ``InitialCondition`` dicts (the grid points).
        seeds: distinct seed indices in ``0..MAX_SEED``.
        baseline: also run the straight-push row.
        jitter_mm, jitter_deg: start-pose spread of seeds > 0, ± mm / ± degrees, in [0, 5].
        jitter_key: first element of the start-pose RNG key (see :mod:`server.workflows.seeds`).
        episode_seed_base: episode seed of seed index s is ``episode_seed_base + s``.

    Raises :class:`~server.errors.Invalid` naming the field (``model_ids``, ``lines``, ``conditions``,
    ``seeds``, ``jitter_mm``, ``jitter_deg``) and the allowed range; a bad line or condition raises the
    core's :class:`~sim.errors.InvalidParameterError` (its ``field`` and ``allowed``).
    """

    model_ids: tuple[str, ...]
    lines: tuple[dict[str, Any], ...]
    conditions: tuple[dict[str, Any], ...]
    seeds: tuple[int, ...]
    baseline: bool = False
    jitter_mm: float = 0.0
    jitter_deg: float = 0.0
    jitter_key: int = 0
    episode_seed_base: int = 0

    def __post_init__(self) -> None:
        ids = [str(m) for m in _non_empty("model_ids", self.model_ids)]
        lines = [LineType.from_dict(line).to_dict() for line in _non_empty("lines", self.lines)]
        conditions = [InitialCondition.from_dict(c).to_dict() for c in _non_empty("conditions", self.conditions)]
        seeds = _non_empty("seeds", self.seeds)
        for seed in seeds:
            if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
                raise Invalid(f"got {seed!r}", field="seeds", allowed=f"integers in 0..{MAX_SEED}")
        for name in ("jitter_mm", "jitter_deg"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= MAX_JITTER):
                raise Invalid(f"{value!r} is out of range", field=name, allowed=f"[0, {MAX_JITTER:g}]")
        object.__setattr__(self, "model_ids", tuple(ids))
        object.__setattr__(self, "lines", tuple(lines))
        object.__setattr__(self, "conditions", tuple(conditions))
        object.__setattr__(self, "seeds", tuple(int(s) for s in seeds))
        if self.n_runs > MAX_SWEEP_RUNS:
            raise Invalid(
                f"the grid has {self.n_runs} runs", field="seeds", allowed=f"a grid of at most {MAX_SWEEP_RUNS} runs"
            )
        ids_seen = {run.task_id for run in self.runs()}
        if len(ids_seen) != self.n_runs:
            raise Invalid(
                "the grid repeats a (model, line, condition, seed) combination",
                field="lines",
                allowed="distinct model ids, line names, conditions and seeds",
            )

    @property
    def rows(self) -> tuple[str, ...]:
        return ROWS if self.baseline else ROWS[:1]

    @property
    def n_runs(self) -> int:
        return len(self.rows) * len(self.model_ids) * len(self.lines) * len(self.conditions) * len(self.seeds)

    def grid_params(self) -> dict[str, Any]:
        """The grid as plain JSON (the REST sweep's stored spec and job parameters)."""
        return {
            "model_ids": list(self.model_ids),
            "lines": list(self.lines),
            "conditions": list(self.conditions),
            "seeds": list(self.seeds),
        }

    def runs(self) -> list[SweepRun]:
        """Every run, in row, model, line, condition, seed order."""
        starts = [
            [
                start_pose(
                    InitialCondition.from_dict(condition),
                    key=self.jitter_key,
                    condition_index=ci,
                    seed=seed,
                    offset_mm=self.jitter_mm,
                    roll_deg=self.jitter_deg,
                ).to_dict()
                for seed in self.seeds
            ]
            for ci, condition in enumerate(self.conditions)
        ]
        return [
            SweepRun(
                task_id=task_id(model_id, line["name"], condition, seed, row),
                row=row,
                model_id=model_id,
                line=line,
                condition=condition,
                condition_key=condition_key(condition),
                start=starts[ci][si],
                seed=seed,
                episode_seed=self.episode_seed_base + seed,
            )
            for row in self.rows
            for model_id in self.model_ids
            for line in self.lines
            for ci, condition in enumerate(self.conditions)
            for si, seed in enumerate(self.seeds)
        ]


def task_arguments(
    run: SweepRun, *, config: ControllerConfig | None = None, table: CorrectionTable | None = None
) -> dict[str, Any]:
    """Keyword arguments of :func:`server.workflows.insertion.insertion_task` for ``run``, without the model.

    The straight-push row corrects nothing (:data:`NO_CORRECTION`, roll from the table); the model's row
    uses ``config`` / ``table`` (None: the controller's defaults, passed as nothing).
    """
    arguments: dict[str, Any] = {"line": run.line, "condition": run.start, "seed": run.episode_seed}
    if run.row == "none":
        arguments["config"] = straight_push_config(config or ControllerConfig()).to_dict()
        arguments["table"] = NO_CORRECTION.to_dict()
    else:
        if config is not None:
            arguments["config"] = config.to_dict()
        if table is not None:
            arguments["table"] = table.to_dict()
    return arguments


def group_by_cell(
    runs: Sequence[SweepRun], results: Mapping[str, Mapping[str, Any]]
) -> list[tuple[SweepRun, list[Mapping[str, Any]]]]:
    """``(first run, results in seed order)`` per (row, model, line, condition), in grid order."""
    cells: dict[tuple[str, str, str, str], tuple[SweepRun, list[Mapping[str, Any]]]] = {}
    for run in runs:
        key = (run.row, run.model_id, run.line["name"], run.condition_key)
        cells.setdefault(key, (run, []))[1].append(results[run.task_id])
    return list(cells.values())

"""Operating envelope of a model: success over a grid of initial conditions (``liveline sweep``).

The paper tests three initial conditions; a user placing a real sleeve wants to know how far from them the
method still works. A sweep runs one model on one line over the cartesian product of lateral offsets,
vertical offsets and sleeve rolls, ``seeds`` insertions per grid point. As in ``liveline paper``, seed 0
starts from the exact grid point and seed s > 0 from a pose jittered uniformly by ±``jitter_mm`` /
±``jitter_deg`` (the same jittered poses for every row), so a rate is the robustness *near* the point.

With ``baseline=True`` each grid point is also run with an all-zero correction table (the straight push,
classifier consulted but ignored): the difference between the two rows is what the corrections buy.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from server.errors import Invalid
from server.workflows.insertion import insertion_task
from server.workflows.parallel import run_tasks
from server.workflows.seeds import EPISODE_SEED_BASE
from server.workflows.success import summarize
from server.workflows.sweep_spec import ROWS, SweepSpec, group_by_cell, task_arguments
from server.workflows.task_log import TaskLog
from sim.conditions import InitialCondition
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
from sim.line_type import LineType

#: Condition fields in grid order, with the short names used in tables and figures.
AXES = (("x_offset_mm", "x offset, mm"), ("z_offset_mm", "z offset, mm"), ("sleeve_roll_deg", "sleeve roll, °"))
#: First element of the start-pose RNG key of ``liveline sweep`` (the paper keys its poses by its probe seed).
SWEEP_JITTER_KEY = 7


@dataclass(frozen=True)
class SweepCell:
    """Outcome of one row at one grid point over all seeds."""

    row: str  # "lvq" (the model's corrections) or "none" (straight push)
    condition: dict[str, float]  # the grid point (before jitter)
    n: int
    successes: int
    success_rate: float
    mean_insertion_time_s: float | None
    max_force_N: float
    events: dict[str, int] = field(default_factory=dict)
    outcomes: list[str] = field(default_factory=list)  # the event of each seed, in seed order

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class SweepReport:
    """All cells, in row, then grid order (x slowest, roll fastest); ``varied`` names the axes with >1 value."""

    line: str
    seeds: int
    varied: tuple[str, ...]
    cells: list[SweepCell]

    def to_dict(self) -> dict[str, Any]:
        return {
            "line": self.line,
            "seeds": self.seeds,
            "varied": list(self.varied),
            "cells": [c.to_dict() for c in self.cells],
        }

    def table_text(self) -> str:
        """A Markdown table: one line per grid point, one success column per row."""
        rows = sorted({c.row for c in self.cells}, key=ROWS.index)
        head = (
            "| x offset mm | z offset mm | roll ° | "
            + " | ".join(f"{'corrected (model)' if r == 'lvq' else 'straight push'} success" for r in rows)
            + " | mean time s |"
        )
        lines = [head, "|" + "---|" * (4 + len(rows))]
        by_point: dict[tuple[float, ...], dict[str, SweepCell]] = {}
        for cell in self.cells:
            point = tuple(cell.condition[name] for name, _ in AXES)
            by_point.setdefault(point, {})[cell.row] = cell
        for point, cells in by_point.items():
            rates = " | ".join(f"{cells[r].successes}/{cells[r].n}" for r in rows)
            time_s = cells[rows[0]].mean_insertion_time_s
            lines.append(
                f"| {point[0]:g} | {point[1]:g} | {point[2]:g} | {rates} | "
                f"{'—' if time_s is None else f'{time_s:.2f}'} |"
            )
        return "\n".join(lines)


def condition_grid(
    x_offsets_mm: Sequence[float], z_offsets_mm: Sequence[float], rolls_deg: Sequence[float]
) -> list[InitialCondition]:
    """Every combination of the three value lists (each validated against the condition limits)."""
    for name, values in (("x_offset_mm", x_offsets_mm), ("z_offset_mm", z_offsets_mm), ("sleeve_roll_deg", rolls_deg)):
        if not values:
            raise Invalid("needs at least one value", field=name, allowed="a non-empty list of numbers")
        if len(set(values)) != len(values):
            raise Invalid(f"repeats a value in {list(values)}", field=name, allowed="distinct values")
    return [
        InitialCondition(x_offset_mm=x, z_offset_mm=z, sleeve_roll_deg=r)
        for x, z, r in itertools.product(x_offsets_mm, z_offsets_mm, rolls_deg)
    ]


def run_condition_sweep(
    model_npz: bytes,
    model_manifest: str,
    line: LineType,
    conditions: Sequence[InitialCondition],
    *,
    seeds: int = 5,
    baseline: bool = False,
    table: CorrectionTable | None = None,
    config: ControllerConfig | None = None,
    jitter_mm: float = 0.5,
    jitter_deg: float = 0.5,
    workers: int = 1,
    progress: bool = False,
    log: TaskLog | None = None,
) -> SweepReport:
    """Insert ``line`` with the model (``.npz`` bytes + manifest) from every condition, ``seeds`` times each.

    With a ``log`` every finished insertion is kept in it and one already there is not run again (the
    same report as a run without interruption, to the last digit: :func:`~server.workflows.parallel.run_tasks`).

    Raises :class:`~server.errors.Invalid` naming ``conditions``, ``seeds``, ``jitter_mm`` or ``jitter_deg``.
    """
    if not conditions:
        raise Invalid("is empty", field="conditions", allowed="at least one condition")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise Invalid(f"{seeds!r} is not a count", field="seeds", allowed="integers >= 1")
    spec = SweepSpec(
        model_ids=("model",),
        lines=(line.to_dict(),),
        conditions=tuple(c.to_dict() for c in conditions),
        seeds=tuple(range(seeds)),
        baseline=baseline,
        jitter_mm=jitter_mm,
        jitter_deg=jitter_deg,
        jitter_key=SWEEP_JITTER_KEY,
        episode_seed_base=EPISODE_SEED_BASE,
    )
    table = table or CorrectionTable.restoring()
    config = config or ControllerConfig()
    runs = spec.runs()
    tasks = [
        dict(task_arguments(run, config=config, table=table), model_npz=model_npz, model_manifest=model_manifest)
        for run in runs
    ]
    results = run_tasks(insertion_task, tasks, workers=workers, progress=progress, desc="sweep", store=log)
    by_id = {run.task_id: result for run, result in zip(runs, results, strict=True)}
    cells = []
    for first, group in group_by_cell(runs, by_id):
        summary = summarize(group)
        cells.append(SweepCell(row=first.row, condition=first.condition, **summary.to_dict()))
    varied = tuple(name for name, _ in AXES if len({c.to_dict()[name] for c in conditions}) > 1)
    return SweepReport(line=line.name, seeds=seeds, varied=varied, cells=cells)

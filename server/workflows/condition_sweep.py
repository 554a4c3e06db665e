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
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from server.errors import Invalid
from server.workflows.insertion import NO_CORRECTION, insertion_task, jitter_condition, straight_push_config
from server.workflows.parallel import run_tasks
from sim.conditions import InitialCondition
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
from sim.line_type import LineType

#: Condition fields in grid order, with the short names used in tables and figures.
AXES = (("x_offset_mm", "x offset, mm"), ("z_offset_mm", "z offset, mm"), ("sleeve_roll_deg", "sleeve roll, °"))
#: Largest grid (points × seeds × rows) one sweep runs.
MAX_RUNS = 5000
ROWS = ("lvq", "none")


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
        by_point: dict[tuple, dict[str, SweepCell]] = {}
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
) -> SweepReport:
    """Insert ``line`` with the model (``.npz`` bytes + manifest) from every condition, ``seeds`` times each."""
    if not conditions:
        raise Invalid("is empty", field="conditions", allowed="at least one condition")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise Invalid(f"{seeds!r} is not a count", field="seeds", allowed="integers >= 1")
    for name, value in (("jitter_mm", jitter_mm), ("jitter_deg", jitter_deg)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= 5):
            raise Invalid(f"{value!r} is out of range", field=name, allowed="[0, 5]")
    rows = ROWS if baseline else ROWS[:1]
    n_runs = len(conditions) * seeds * len(rows)
    if n_runs > MAX_RUNS:
        raise Invalid(f"the grid has {n_runs} runs", field="seeds", allowed=f"at most {MAX_RUNS} runs")
    table = table or CorrectionTable.restoring()
    config = config or ControllerConfig()
    # Seed s starts every row from the same pose, so the two rows are a paired comparison.
    starts = [
        [
            cond
            if s == 0
            else jitter_condition(cond, np.random.default_rng([7, ci, s]), offset_mm=jitter_mm, roll_deg=jitter_deg)
            for s in range(seeds)
        ]
        for ci, cond in enumerate(conditions)
    ]
    tasks = [
        {
            "model_npz": model_npz,
            "model_manifest": model_manifest,
            "line": line.to_dict(),
            "condition": starts[ci][s].to_dict(),
            "seed": 1000 + s,
            "config": (straight_push_config(config) if row == "none" else config).to_dict(),
            "table": (NO_CORRECTION if row == "none" else table).to_dict(),
            "trace_every": 0,
        }
        for row in rows
        for ci in range(len(conditions))
        for s in range(seeds)
    ]
    results = iter(run_tasks(insertion_task, tasks, workers=workers, progress=progress, desc="sweep"))
    cells = []
    for row in rows:
        for cond in conditions:
            runs = [next(results) for _ in range(seeds)]
            ok = [r for r in runs if r["success"]]
            events: dict[str, int] = {}
            for r in runs:
                events[r["event"]] = events.get(r["event"], 0) + 1
            cells.append(
                SweepCell(
                    row=row,
                    condition=cond.to_dict(),
                    n=seeds,
                    successes=len(ok),
                    success_rate=len(ok) / seeds,
                    mean_insertion_time_s=float(np.mean([r["insertion_time_s"] for r in ok])) if ok else None,
                    max_force_N=float(max(r["max_force_N"] for r in runs)),
                    events=events,
                    outcomes=[r["event"] for r in runs],
                )
            )
    varied = tuple(name for name, _ in AXES if len({c.to_dict()[name] for c in conditions}) > 1)
    return SweepReport(line=line.name, seeds=seeds, varied=varied, cells=cells)

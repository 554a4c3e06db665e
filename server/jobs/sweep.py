"""Sweeps: models × lines × conditions × seeds of autonomous insertions, fanned out as executor tasks.

Every run of the grid is one task with a deterministic id ``<model id>/<line name>/<condition key>/s<seed>``
(the condition key is a digest of its canonical JSON), so a resumed or retried sweep recognises the runs
it already has, and each run's result is written exactly once (``job_task_results``). The seed is the
episode seed of the run; the same (model, line, condition, seed) reproduces the same run anywhere.

Task functions take plain values and rebuild the objects inside the worker: the model as its ``.npz``
bytes + JSON manifest (loaded without pickle), the line as a ``LineType`` dict, the condition as an
``InitialCondition`` dict.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from server.errors import Invalid
from server.jobs.context import JobContext

#: Largest accepted grid (runs per sweep).
MAX_RUNS = 100_000

ModelLoader = Callable[[str], tuple[bytes, str]]
ResultHook = Callable[[JobContext, "SweepRun", dict[str, Any]], None]


@dataclass(frozen=True)
class SweepRun:
    """One cell × seed of the grid (plain JSON values)."""

    task_id: str
    model_id: str
    line: dict[str, Any]
    condition: dict[str, Any]
    condition_key: str
    seed: int


def condition_key(condition: Mapping[str, Any]) -> str:
    """A short deterministic key of ``condition``: sha1 of its canonical JSON, 10 hex digits."""
    canonical = json.dumps(dict(condition), sort_keys=True, separators=(",", ":"))
    return "c" + hashlib.sha1(canonical.encode()).hexdigest()[:10]


def task_id(model_id: str, line_name: str, condition: Mapping[str, Any], seed: int) -> str:
    """The deterministic task id of one run."""
    return f"{model_id}/{line_name}/{condition_key(condition)}/s{int(seed)}"


def _list(params: Mapping[str, Any], name: str) -> list[Any]:
    value = params.get(name)
    if not isinstance(value, (list, tuple)) or not value:
        raise Invalid("must be a non-empty list", field=name)
    return list(value)


def build_grid(
    model_ids: Sequence[str],
    lines: Sequence[Mapping[str, Any]],
    conditions: Sequence[Mapping[str, Any]],
    seeds: Sequence[int],
) -> list[SweepRun]:
    """All runs of the grid, in model, line, condition, seed order; validates lines and conditions."""
    from sim.conditions import InitialCondition
    from sim.line_type import LineType

    params = {"model_ids": model_ids, "lines": lines, "conditions": conditions, "seeds": seeds}
    for name in params:
        _list(params, name)
    line_dicts = [LineType.from_dict(line).to_dict() for line in lines]
    condition_dicts = [InitialCondition.from_dict(c).to_dict() for c in conditions]
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise Invalid(f"got {seed!r}", field="seeds", allowed="integers >= 0")
    n_runs = len(model_ids) * len(line_dicts) * len(condition_dicts) * len(seeds)
    if n_runs > MAX_RUNS:
        raise Invalid(f"the grid has {n_runs} runs", field="seeds", allowed=f"<= {MAX_RUNS} runs in all")
    runs = []
    for model_id in model_ids:
        for line in line_dicts:
            for condition in condition_dicts:
                for seed in seeds:
                    runs.append(
                        SweepRun(
                            task_id(model_id, line["name"], condition, seed),
                            str(model_id),
                            line,
                            condition,
                            condition_key(condition),
                            int(seed),
                        )
                    )
    if len({run.task_id for run in runs}) != len(runs):
        raise Invalid(
            "the grid repeats a (model, line, condition, seed) combination",
            field="lines",
            allowed="distinct model ids, line names, conditions and seeds",
        )
    return runs


def insertion_task(
    *, model_npz: bytes, model_manifest: str, line: dict[str, Any], condition: dict[str, Any], seed: int
) -> dict[str, Any]:
    """Run one headless insertion in the worker and return its JSON summary (plus the seed)."""
    from server.workflows.insertion import insertion_task as run_one

    summary = run_one(model_npz, model_manifest, line, condition, int(seed))
    summary["seed"] = int(seed)
    return summary


def summarize(runs: Sequence[SweepRun], results: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The success table: one row per (model, line, condition) with counts, success rate, mean time."""
    cells: dict[tuple[str, str, str], dict[str, Any]] = {}
    for run in runs:
        key = (run.model_id, run.line["name"], run.condition_key)
        cell = cells.setdefault(
            key,
            {
                "model_id": run.model_id,
                "line": run.line["name"],
                "condition": run.condition,
                "n": 0,
                "successes": 0,
                "_times": [],
            },
        )
        result = results[run.task_id]
        cell["n"] += 1
        if result.get("success"):
            cell["successes"] += 1
            cell["_times"].append(float(result["insertion_time_s"]))
    table = []
    for cell in cells.values():
        times = cell.pop("_times")
        cell["success_rate"] = cell["successes"] / cell["n"]
        cell["mean_insertion_time_s"] = sum(times) / len(times) if times else None
        table.append(cell)
    return table


def make_sweep_job(
    load_model: ModelLoader,
    *,
    on_result: ResultHook | None = None,
    task_fn: Callable[..., dict[str, Any]] = insertion_task,
) -> Callable[..., dict[str, Any]]:
    """The job function of kind ``"sweep"`` (register it idempotent: a lost sweep resumes).

    Args:
        load_model: ``model_id -> (npz bytes, manifest JSON)`` from the artifact store.
        on_result: called in the job thread once per newly finished run (e.g. to store a ``runs`` row).
        task_fn: the per-run task (default :func:`insertion_task`), same keyword arguments.

    Job parameters: ``model_ids`` (list of str), ``lines`` (``LineType`` dicts), ``conditions``
    (``InitialCondition`` dicts), ``seeds`` (ints >= 0); further parameters (a services-side sweep id)
    are left to ``on_result``, which sees them in ``ctx.params``. Result: ``{"n_runs", "table"}``.
    """

    def sweep_job(
        ctx: JobContext,
        *,
        model_ids: list[str],
        lines: list[dict[str, Any]],
        conditions: list[dict[str, Any]],
        seeds: list[int],
        **_extra: Any,
    ) -> dict[str, Any]:
        runs = build_grid(model_ids, lines, conditions, seeds)
        models = {model_id: load_model(model_id) for model_id in dict.fromkeys(model_ids)}
        tasks = {
            run.task_id: {
                "model_npz": models[run.model_id][0],
                "model_manifest": models[run.model_id][1],
                "line": run.line,
                "condition": run.condition,
                "seed": run.seed,
            }
            for run in runs
        }
        by_id = {run.task_id: run for run in runs}
        hook = None
        if on_result is not None:

            def hook(tid: str, result: dict[str, Any]) -> None:
                on_result(ctx, by_id[tid], result)

        results = ctx.map_tasks(task_fn, tasks, on_result=hook)
        return {"n_runs": len(runs), "table": summarize(runs, results)}

    return sweep_job

"""The REST sweep job: a :class:`~server.workflows.sweep_spec.SweepSpec` fanned out as executor tasks.

Every run is one task with the spec's deterministic id, so a resumed or retried sweep recognises the runs
it already has, and each run's result is written exactly once (``job_task_results``). The episode seed of
a run is its seed; the same (model, line, condition, seed) reproduces the same run anywhere. Each task is
the one insertion runner, :func:`server.workflows.insertion.insertion_task`, with plain arguments: the
model as its ``.npz`` bytes + JSON manifest, the line and condition as dicts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from server.jobs.context import JobContext
from server.workflows.insertion import insertion_task
from server.workflows.success import summarize
from server.workflows.sweep_spec import SweepRun, SweepSpec, group_by_cell, task_arguments

ModelLoader = Callable[[str], tuple[bytes, str]]
ResultHook = Callable[[JobContext, SweepRun, dict[str, Any]], None]


def success_table(runs: Sequence[SweepRun], results: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The REST success table: one row per (model, line, condition) with counts, rate and mean time."""
    table = []
    for first, group in group_by_cell(runs, results):
        summary = summarize(group)
        table.append(
            {
                "model_id": first.model_id,
                "line": first.line["name"],
                "condition": first.condition,
                "n": summary.n,
                "successes": summary.successes,
                "success_rate": summary.success_rate,
                "mean_insertion_time_s": summary.mean_insertion_time_s,
            }
        )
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

    Job parameters: :meth:`SweepSpec.grid_params` (``model_ids``, ``lines``, ``conditions``, ``seeds``);
    further parameters (a services-side sweep id) are left to ``on_result``, which sees them in
    ``job_context.params``. Result: ``{"n_runs", "table"}``.
    """

    def sweep_job(
        job_context: JobContext,
        *,
        model_ids: list[str],
        lines: list[dict[str, Any]],
        conditions: list[dict[str, Any]],
        seeds: list[int],
        **_extra: Any,
    ) -> dict[str, Any]:
        spec = SweepSpec(
            model_ids=tuple(model_ids), lines=tuple(lines), conditions=tuple(conditions), seeds=tuple(seeds)
        )
        runs = spec.runs()
        models = {model_id: load_model(model_id) for model_id in spec.model_ids}
        tasks = {
            run.task_id: dict(
                task_arguments(run), model_npz=models[run.model_id][0], model_manifest=models[run.model_id][1]
            )
            for run in runs
        }
        by_id = {run.task_id: run for run in runs}
        hook = None
        if on_result is not None:

            def hook(tid: str, result: dict[str, Any]) -> None:
                on_result(job_context, by_id[tid], result)

        results = job_context.map_tasks(task_fn, tasks, on_result=hook)
        return {"n_runs": len(runs), "table": success_table(runs, results)}

    return sweep_job

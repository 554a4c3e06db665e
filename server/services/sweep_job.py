"""The REST sweep job: a :class:`~server.workflows.sweep_spec.SweepSpec` fanned out as executor tasks.

Every run is one task with the spec's deterministic id, so a resumed or retried sweep recognises the runs
it already has, and each run's result is written exactly once (``job_task_results``). The episode seed of
a run is its seed; the same (model, line, condition, seed) reproduces the same run anywhere. Each task is
the one insertion runner, :func:`server.workflows.insertion.insertion_task`, with plain arguments: the
model as its ``.npz`` bytes + JSON manifest, the line and condition as dicts.

A run that fails on purpose in a core (a :class:`~sim.errors.SimError` such as an unreachable start pose, or a
:class:`~learning.errors.LearningError`) is that *cell's* outcome, not the sweep's: it is recorded as a run with
event :data:`FAILED_EVENT` and its error, and counted in its table row (``n_failed``, ``error``), so one bad
line does not throw away the table of the others. Any other exception (a bug, a lost worker) and a
cancellation still end the whole sweep.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from learning.errors import LearningError
from server.jobs.context import JobContext
from server.workflows.insertion import insertion_task
from server.workflows.success import summarize
from server.workflows.sweep_spec import SweepRun, SweepSpec, group_by_cell, task_arguments
from sim.errors import SimError

ModelLoader = Callable[[str], tuple[bytes, str]]
ResultHook = Callable[[JobContext, SweepRun, dict[str, Any]], None]

#: The event of a run whose insertion could not be simulated (its ``error`` says why).
FAILED_EVENT = "failed"
#: Longest error message kept per run, characters (the runs table's column holds 1000).
MAX_ERROR_CHARS = 1000


def failed_result(exc: BaseException) -> dict[str, Any]:
    """The result of a run that raised ``exc``: no success, no time, no force, and the error text."""
    return {
        "success": False,
        "event": FAILED_EVENT,
        "insertion_time_s": None,
        "final_depth_m": None,
        "max_force_N": 0.0,
        "timeline": [],
        "error": f"{type(exc).__name__}: {exc}"[:MAX_ERROR_CHARS],
    }


def guarded_task(*, run_fn: Callable[..., dict[str, Any]], **arguments: Any) -> dict[str, Any]:
    """``run_fn(**arguments)``, or :func:`failed_result` when it fails on purpose in a core.

    Module level (not a closure) so that a Dask worker can unpickle it by reference.
    """
    try:
        return run_fn(**arguments)
    except (SimError, LearningError) as exc:
        return failed_result(exc)


def success_table(runs: Sequence[SweepRun], results: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The REST success table: one row per (model, line, condition) with counts, rate and mean time."""
    table = []
    for first, group in group_by_cell(runs, results):
        summary = summarize(group)
        errors = [r["error"] for r in group if r.get("error")]
        table.append(
            {
                "model_id": first.model_id,
                "line": first.line["name"],
                "condition": first.condition,
                "n": summary.n,
                "successes": summary.successes,
                "success_rate": summary.success_rate,
                "mean_insertion_time_s": summary.mean_insertion_time_s,
                "n_failed": len(errors),
                "error": errors[0] if errors else None,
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

        results = job_context.map_tasks(guarded_task, tasks, shared={"run_fn": task_fn}, on_result=hook)
        return {"n_runs": len(runs), "table": success_table(runs, results)}

    return sweep_job

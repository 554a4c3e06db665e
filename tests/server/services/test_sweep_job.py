"""The REST sweep job (server/services/sweep_job.py) over its spec (server/workflows/sweep_spec.py):
deterministic task ids, validation, the success table, and one real headless insertion sweep whose runs
reproduce from their seeds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learning.lvq import LVQClassifier
from learning.model_file import save_model
from server.errors import Invalid
from server.jobs import JobManager, JobState, ThreadExecutor
from server.services.sweep_job import make_sweep_job, success_table
from server.workflows.insertion import insertion_task
from server.workflows.sweep_spec import MAX_SWEEP_RUNS, SweepSpec, condition_key, task_id
from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS
from sim.errors import SimError
from tests.server.jobs_db import sqlite_database

LINE_A = get_line("A").to_dict()
LINE_B = get_line("B").to_dict()
COND = [PAPER_CONDITIONS[1].to_dict(), PAPER_CONDITIONS[2].to_dict()]


def build_grid(model_ids, lines, conditions, seeds):
    return SweepSpec(model_ids=model_ids, lines=lines, conditions=conditions, seeds=seeds).runs()


def test_grid_is_the_full_product_with_unique_deterministic_ids():
    runs = build_grid(["m1", "m2"], [LINE_A, LINE_B], COND, [0, 1, 2])
    assert len(runs) == 2 * 2 * 2 * 3
    assert len({run.task_id for run in runs}) == len(runs)
    again = build_grid(["m1", "m2"], [LINE_A, LINE_B], COND, [0, 1, 2])
    assert [r.task_id for r in runs] == [r.task_id for r in again]
    first = runs[0]
    assert first.task_id == f"m1/{LINE_A['name']}/{condition_key(COND[0])}/s0" and first.seed == 0


@given(
    st.dictionaries(
        st.sampled_from(["x_offset_mm", "z_offset_mm", "sleeve_roll_deg"]),
        st.floats(-5, 5, allow_nan=False),
        min_size=3,
        max_size=3,
    )
)
def test_condition_key_ignores_key_order(condition):
    reordered = dict(reversed(list(condition.items())))
    assert condition_key(condition) == condition_key(reordered)
    assert task_id("m", "A", condition, 3) == task_id("m", "A", reordered, 3)


@pytest.mark.parametrize(
    "field, args",
    [
        ("model_ids", ([], [LINE_A], COND, [0])),
        ("seeds", (["m"], [LINE_A], COND, [-1])),
        ("seeds", (["m"], [LINE_A], COND, [True])),
        ("lines", (["m", "m"], [LINE_A], COND, [0])),
    ],
)
def test_bad_grids_are_rejected_naming_the_field(field, args):
    with pytest.raises(Invalid) as err:
        build_grid(*args)
    assert err.value.field == field


def test_a_grid_over_the_cap_is_rejected_naming_seeds():
    seeds = list(range(MAX_SWEEP_RUNS // 2 + 1))
    with pytest.raises(Invalid) as err:
        build_grid(["m"], [LINE_A], COND, seeds)
    assert err.value.field == "seeds" and str(MAX_SWEEP_RUNS) in err.value.allowed


def test_success_table_counts_and_averages_per_cell():
    runs = build_grid(["m"], [LINE_A], COND[:1], [0, 1, 2])
    results = {
        runs[0].task_id: {"success": True, "event": "inserted", "insertion_time_s": 4.0, "max_force_N": 1.0},
        runs[1].task_id: {"success": False, "event": "jammed", "insertion_time_s": 9.0, "max_force_N": 2.0},
        runs[2].task_id: {"success": True, "event": "inserted", "insertion_time_s": 6.0, "max_force_N": 1.5},
    }
    (row,) = success_table(runs, results)
    assert list(row) == [
        "model_id",
        "line",
        "condition",
        "n",
        "successes",
        "success_rate",
        "mean_insertion_time_s",
        "n_failed",
        "error",
    ]
    assert (row["n"], row["successes"]) == (3, 2)
    assert row["success_rate"] == pytest.approx(2 / 3) and row["mean_insertion_time_s"] == pytest.approx(5.0)


@pytest.mark.slow
def test_real_insertion_sweep_stores_every_run_once_and_reproduces(tmp_path):
    rng = np.random.default_rng(0)
    model = LVQClassifier(n_prototypes=36, max_epochs=3, random_state=0).fit(
        rng.standard_normal((360, 5)), np.repeat(np.arange(1, 19), 20)
    )
    save_model(model, tmp_path / "model")
    files = ((tmp_path / "model.npz").read_bytes(), (tmp_path / "model.json").read_text())
    stored = []
    with sqlite_database(tmp_path) as db:
        jobs = JobManager(db, executor=ThreadExecutor(2), heartbeat_s=0.5, lease_s=30)
        jobs.register(
            "sweep",
            make_sweep_job(lambda model_id: files, on_result=lambda ctx, run, result: stored.append(run.task_id)),
            idempotent=True,
        )
        jobs.start()
        try:
            info = jobs.wait(
                jobs.submit(
                    "sweep", {"model_ids": ["m"], "lines": [LINE_A], "conditions": COND[:1], "seeds": [0, 1]}
                ).id,
                timeout_s=300,
            )
            results = jobs.task_results(info.id)
        finally:
            jobs.shutdown()
    assert info.state is JobState.SUCCEEDED, info.error
    assert info.result["n_runs"] == 2 and info.result["table"][0]["n"] == 2
    assert sorted(stored) == sorted(results) and len(results) == 2
    again = insertion_task(model_npz=files[0], model_manifest=files[1], line=LINE_A, condition=COND[0], seed=1)
    assert again == results[task_id("m", LINE_A["name"], COND[0], 1)]


def _fake_insertion(*, line, seed, **_):
    """A run that fails in the core for line "bad" (as an unreachable layout does), else succeeds."""
    if line["name"] == "bad":
        raise SimError("inverse kinematics of left/ft did not converge")
    return {"success": True, "event": "inserted", "insertion_time_s": 1.0 + seed, "max_force_N": 2.0, "timeline": []}


def test_a_failing_cell_is_recorded_per_cell_and_the_sweep_keeps_its_table(tmp_path):
    bad = dict(LINE_B, name="bad")
    stored: dict[str, dict] = {}
    with sqlite_database(tmp_path) as db:
        jobs = JobManager(db, executor=ThreadExecutor(2), heartbeat_s=0.5, lease_s=30)
        job_fn = make_sweep_job(
            lambda model_id: (b"", "{}"),
            on_result=lambda ctx, run, result: stored.setdefault(run.task_id, result),
            task_fn=_fake_insertion,
        )
        jobs.register("sweep", job_fn, idempotent=True)
        jobs.start()
        try:
            params = {"model_ids": ["m"], "lines": [LINE_A, bad], "conditions": COND[:1], "seeds": [0, 1]}
            info = jobs.wait(jobs.submit("sweep", params).id, timeout_s=60)
        finally:
            jobs.shutdown()
    assert info.state is JobState.SUCCEEDED, info.error
    rows = {row["line"]: row for row in info.result["table"]}
    assert rows[LINE_A["name"]]["successes"] == 2 and rows[LINE_A["name"]]["n_failed"] == 0
    assert rows["bad"]["successes"] == 0 and rows["bad"]["n_failed"] == 2
    assert "inverse kinematics" in rows["bad"]["error"]
    assert len(stored) == 4 and sum(1 for r in stored.values() if r["event"] == "failed") == 2

"""Durable jobs: state machine, progress, cancel, leases and heartbeats, the crash reconciler.

Runs on a temporary SQLite file and, when LIVELINE_TEST_DATABASE_URL is set, on PostgreSQL too.
Job functions are real (seeded numpy work, event-gated loops); nothing is mocked.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from datetime import timedelta
from pathlib import Path

import numpy as np
import psutil
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from server.db.base import utcnow
from server.errors import Conflict, Invalid, NotFound
from server.jobs import JobManager, JobState, ThreadExecutor, reconcile
from server.jobs.owner import current_owner, owner_is_dead
from server.jobs.states import TERMINAL_STATES, TRANSITIONS, can_transition, check_transition
from server.jobs.store import JobStore
from tests.server.jobs_db import postgres_database, postgres_url, sqlite_database
from tests.wait import wait_until

ROOT = Path(__file__).resolve().parents[3]
#: An owner on another host: never declared dead by pid, only by its lease.
REMOTE_OWNER = "elsewhere.example:4242:1700000000000:abcd1234"


@pytest.fixture(params=["sqlite", "postgresql"])
def db(request, tmp_path):
    if request.param == "sqlite":
        with sqlite_database(tmp_path) as database:
            yield database
        return
    url = postgres_url()
    if url is None:
        print("PostgreSQL job tests skipped: LIVELINE_TEST_DATABASE_URL is not set")
        pytest.skip("LIVELINE_TEST_DATABASE_URL is not set (PostgreSQL variant)")
    with postgres_database(url) as database:
        yield database


@pytest.fixture
def manager(db):
    jobs = JobManager(db, executor=ThreadExecutor(2), heartbeat_s=0.1, lease_s=2.0)
    yield jobs
    jobs.shutdown(wait_s=5)


def seeded_sum(*, seed: int, n: int) -> dict:
    """A small reproducible task: the sum of n standard normals drawn with ``seed``."""
    return {"seed": seed, "sum": float(np.random.default_rng(seed).standard_normal(n).sum())}


# ------------------------------------------------------------------------------------------ state machine
def test_transition_table_matches_the_documented_machine():
    allowed = {(a.value, b.value) for a, targets in TRANSITIONS.items() for b in targets}
    assert allowed == {
        ("queued", "running"),
        ("queued", "cancelled"),
        ("queued", "failed"),
        ("running", "succeeded"),
        ("running", "failed"),
        ("running", "cancelled"),
        ("running", "queued"),
    }
    for state in TERMINAL_STATES:
        assert not TRANSITIONS[state]
        with pytest.raises(Conflict, match="terminal"):
            check_transition(state, JobState.RUNNING)


OPERATIONS = st.lists(
    st.sampled_from(["claim", "succeed", "fail", "cancel", "lose", "progress"]), min_size=1, max_size=8
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=OPERATIONS)
def test_any_operation_sequence_follows_the_state_machine(db, ops):
    store = JobStore(db)
    owner = REMOTE_OWNER
    job = store.create("prop", {"ops": ops}, idempotent=True, max_attempts=2)
    previous = store.get(job.id).state
    for op in ops:
        if op == "claim":
            store.claim(job.id, owner, lease_s=60)
        elif op in ("succeed", "fail"):
            store.finish(
                job.id,
                owner,
                JobState.SUCCEEDED if op == "succeed" else JobState.FAILED,
                result={"ok": True},
                error="x" if op == "fail" else None,
            )
        elif op == "cancel":
            try:
                store.request_cancel(job.id)
            except Conflict:
                assert previous in (JobState.SUCCEEDED, JobState.FAILED)
        elif op == "lose":
            reconcile(store, now=utcnow() + timedelta(seconds=120))
        else:
            try:
                store.set_progress(job.id, owner, 0.5)
            except Invalid:
                pytest.fail("valid progress rejected")
        current = store.get(job.id)
        if current.state is not previous:
            assert can_transition(previous, current.state), f"{previous} -> {current.state} after {op}"
        if current.state is JobState.RUNNING:
            assert current.lease_owner == owner and current.lease_expires_at is not None
        if current.terminal:
            assert current.lease_owner is None and current.finished_at is not None
        previous = current.state


# ------------------------------------------------------------------------------------------ running jobs
def test_job_reports_progress_then_succeeds_with_result(manager):
    gate = threading.Event()
    reached = threading.Event()

    def work(ctx, *, n):
        ctx.progress(0.4, "first half", force=True)
        reached.set()
        gate.wait(10)
        return {"total": sum(range(n))}

    manager.register("work", work)
    manager.start()
    job = manager.submit("work", {"n": 10})
    assert reached.wait(10)
    running = manager.get(job.id)
    assert running.state is JobState.RUNNING
    assert running.progress == pytest.approx(0.4) and running.message == "first half"
    assert running.lease_owner == manager.owner and running.attempts == 1
    gate.set()
    done = manager.wait(job.id, timeout_s=10)
    assert done.state is JobState.SUCCEEDED
    assert done.result == {"total": 45} and done.progress == 1.0
    assert done.started_at <= done.finished_at and done.lease_owner is None
    assert manager.list(kind="work")[0].id == job.id and manager.count(state="succeeded") == 1


def test_exception_in_job_fails_it_with_the_reason(manager):
    def broken(ctx, *, line):
        raise ValueError(f"line {line!r} has no sleeve")

    manager.register("broken", broken)
    manager.start()
    info = manager.wait(manager.submit("broken", {"line": "Z"}).id, timeout_s=10)
    assert info.state is JobState.FAILED
    assert info.error == "ValueError: line 'Z' has no sleeve" and info.result is None


def test_progress_outside_zero_to_one_is_rejected_and_fails_the_job(manager):
    def overshoot(ctx):
        ctx.progress(1.5)

    manager.register("overshoot", overshoot)
    manager.start()
    info = manager.wait(manager.submit("overshoot").id, timeout_s=10)
    assert info.state is JobState.FAILED and "progress" in info.error and "0..1" in info.error


def test_submit_validates_kind_and_params(manager):
    manager.register("ok", lambda ctx: {})
    with pytest.raises(Invalid, match="kind"):
        manager.submit("nope")
    with pytest.raises(Invalid, match="params"):
        manager.submit("ok", {"when": object()})
    with pytest.raises(NotFound, match="job_id"):
        manager.get("job_doesnotexist0000")
    assert manager.count() == 0


def test_non_json_result_fails_the_job(manager):
    manager.register("bad_result", lambda ctx: {"model": object()})
    manager.start()
    info = manager.wait(manager.submit("bad_result").id, timeout_s=10)
    assert info.state is JobState.FAILED and "invalid job result" in info.error


# ------------------------------------------------------------------------------------------ cancel
def test_cancel_queued_job_never_runs(manager):
    ran = []
    manager.register("never", lambda ctx: ran.append(1) or {})
    manager.register("after", lambda ctx: {})
    job = manager.submit("never")  # not started yet: stays queued
    cancelled = manager.cancel(job.id)
    assert cancelled.state is JobState.CANCELLED
    manager.start()
    # A job submitted later has run to its end, so the manager has been through its queue.
    assert manager.wait(manager.submit("after").id, timeout_s=10).state is JobState.SUCCEEDED
    assert not ran and manager.get(job.id).state is JobState.CANCELLED


def test_cancel_running_job_stops_it_at_a_checkpoint(manager):
    steps = []

    def loop(ctx):
        for i in range(10_000):
            steps.append(i)
            ctx.progress(i / 10_000)
            time.sleep(0.005)
        return {}

    manager.register("loop", loop)
    manager.start()
    job = manager.submit("loop")
    wait_until(lambda: steps, timeout_s=10, what="the job's first step")
    assert manager.cancel(job.id).cancel_requested
    info = manager.wait(job.id, timeout_s=10)
    assert info.state is JobState.CANCELLED and len(steps) < 10_000
    assert manager.cancel(job.id).state is JobState.CANCELLED  # cancelling twice is harmless


def test_cancel_finished_job_is_a_conflict(manager):
    manager.register("quick", lambda ctx: {"v": 1})
    manager.start()
    job = manager.wait(manager.submit("quick").id, timeout_s=10)
    with pytest.raises(Conflict, match="already succeeded"):
        manager.cancel(job.id)
    assert manager.get(job.id).state is JobState.SUCCEEDED


def test_cancel_interrupts_a_fan_out(manager):
    started = threading.Event()

    def slow(*, i):
        started.set()
        time.sleep(0.2)
        return {"i": i}

    manager.register("fan", lambda ctx: ctx.map_tasks(slow, {f"t{i}": {"i": i} for i in range(40)}))
    manager.start()
    job = manager.submit("fan")
    assert started.wait(10)
    manager.cancel(job.id)
    info = manager.wait(job.id, timeout_s=10)
    assert info.state is JobState.CANCELLED
    assert len(manager.task_results(job.id)) < 40


# ------------------------------------------------------------------------------------------ leases
def test_heartbeat_renews_the_lease_of_a_running_job(manager):
    gate = threading.Event()
    manager.register("hold", lambda ctx: gate.wait(10) and {})
    manager.start()
    job = manager.submit("hold")
    first = wait_until(
        lambda: manager.get(job.id).lease_expires_at if manager.get(job.id).state is JobState.RUNNING else None,
        timeout_s=10,
        what="the job to run",
    )
    info = wait_until(
        lambda: (found := manager.get(job.id)).lease_expires_at > first and found,
        timeout_s=10,
        what="a renewed lease",
    )
    gate.set()
    assert info.lease_expires_at > first and info.heartbeat_at > info.started_at
    assert manager.wait(job.id, timeout_s=10).state is JobState.SUCCEEDED


def test_reconciler_fails_a_job_whose_lease_expired_with_the_reason(db):
    store = JobStore(db)
    job = store.create("training", {"seed": 1})
    assert store.claim(job.id, REMOTE_OWNER, lease_s=5)
    assert reconcile(store).total == 0  # lease still valid: left alone
    report = reconcile(store, now=utcnow() + timedelta(seconds=6))
    assert report.failed == [job.id]
    info = store.get(job.id)
    assert info.state is JobState.FAILED and info.lease_owner is None
    assert "lease expired" in info.error and REMOTE_OWNER in info.error


def test_reconciler_requeues_idempotent_jobs_until_attempts_run_out(db):
    store = JobStore(db)
    job = store.create("sweep", {}, idempotent=True, max_attempts=2)
    later = utcnow()
    for attempt in (1, 2):
        assert store.claim(job.id, REMOTE_OWNER, lease_s=1, now=later)
        later += timedelta(seconds=5)
        report = reconcile(store, now=later)
        if attempt == 1:
            assert report.requeued == [job.id]
            info = store.get(job.id)
            assert info.state is JobState.QUEUED and "requeued" in info.message
        else:
            assert report.failed == [job.id]
    info = store.get(job.id)
    assert info.state is JobState.FAILED and info.attempts == 2 and "gave up after 2 attempts" in info.error


def test_lost_job_with_pending_cancel_ends_cancelled(db):
    store = JobStore(db)
    job = store.create("training", {})
    store.claim(job.id, REMOTE_OWNER, lease_s=1)
    assert store.request_cancel(job.id).state is JobState.RUNNING
    report = reconcile(store, now=utcnow() + timedelta(seconds=2))
    assert report.cancelled == [job.id] and store.get(job.id).state is JobState.CANCELLED


def test_owner_liveness_uses_pid_and_start_time():
    me = current_owner()
    assert not owner_is_dead(str(me))
    assert not owner_is_dead(REMOTE_OWNER)  # other hosts only expire by lease
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        start_ms = int(round(psutil.Process(child.pid).create_time() * 1000))
        owner = f"{me.host}:{child.pid}:{start_ms}:deadbeef"
        assert not owner_is_dead(owner)
        assert owner_is_dead(f"{me.host}:{child.pid}:{start_ms - 10_000}:deadbeef")  # pid reused
    finally:
        child.kill()
        child.wait()
    assert owner_is_dead(owner)


def test_lease_taken_over_stops_the_old_runner(manager):
    steps = []

    def loop(ctx):
        while True:
            steps.append(1)
            ctx.progress(0.1)
            time.sleep(0.01)

    manager.register("loop", loop)
    manager.start()
    job = manager.submit("loop")
    wait_until(lambda: steps, timeout_s=10, what="the job's first step")
    # Another process's reconciler decides the lease is gone (as after a long stall of this process).
    report = reconcile(manager.store, now=utcnow() + timedelta(seconds=60))
    assert report.failed == [job.id]
    wait_until(lambda: manager.running_ids() == [], timeout_s=10, what="the old runner to stop")
    info = manager.get(job.id)
    assert info.state is JobState.FAILED and "lease expired" in info.error  # not overwritten


def test_start_runs_queued_and_requeued_jobs_and_fails_unknown_kinds(db):
    store = JobStore(db)
    queued = store.create("double", {"x": 2})
    lost = store.create("double", {"x": 5}, idempotent=True)
    store.claim(lost.id, f"{current_owner().host}:999999999:1:gone0000", lease_s=600)  # dead local pid
    orphan = store.create("retired_kind", {})
    jobs = JobManager(db, executor=ThreadExecutor(1), heartbeat_s=0.1, lease_s=2)
    jobs.register("double", lambda ctx, *, x: {"y": 2 * x}, idempotent=True)
    try:
        report = jobs.start()
        assert report.requeued == [lost.id]
        assert jobs.wait(queued.id, 10).result == {"y": 4}
        resumed = jobs.wait(lost.id, 10)
        assert resumed.state is JobState.SUCCEEDED and resumed.result == {"y": 10} and resumed.attempts == 2
        info = jobs.get(orphan.id)
        assert info.state is JobState.FAILED and "retired_kind" in info.error and "double" in info.error
    finally:
        jobs.shutdown()


def test_shutdown_requeues_idempotent_jobs_and_fails_the_others(db):
    started = threading.Barrier(3)

    def loop(ctx):
        started.wait(10)
        while True:
            ctx.progress(0.5)
            time.sleep(0.01)

    jobs = JobManager(db, executor=ThreadExecutor(1), heartbeat_s=0.1, lease_s=2)
    jobs.register("resumable", loop, idempotent=True)
    jobs.register("one_shot", loop)
    jobs.start()
    resumable, one_shot = jobs.submit("resumable").id, jobs.submit("one_shot").id
    started.wait(10)
    jobs.shutdown(wait_s=10)
    assert jobs.get(resumable).state is JobState.QUEUED
    info = jobs.get(one_shot)
    assert info.state is JobState.FAILED and "server shut down" in info.error
    with pytest.raises(Conflict):
        jobs.submit("resumable")

    again = JobManager(db, executor=ThreadExecutor(1), heartbeat_s=0.1, lease_s=2)
    again.register("resumable", lambda ctx: {"resumed": ctx.attempt})
    again.register("one_shot", lambda ctx: {})
    try:
        again.start()
        assert again.wait(resumable, timeout_s=10).result == {"resumed": 2}
    finally:
        again.shutdown()


CHILD = r"""
import sys, time
from server.db.session import Database
from server.jobs import JobManager, ThreadExecutor
jobs = JobManager(Database(sys.argv[1]), executor=ThreadExecutor(1), heartbeat_s=0.2, lease_s=600)
def forever(ctx, *, seed):
    i = 0
    while True:
        i += 1
        ctx.progress(min(i / 1000, 1.0), f"step {i}")
        time.sleep(0.01)
jobs.register("train", forever)
jobs.start()
info = jobs.submit("train", {"seed": 3})
deadline = time.monotonic() + 30
while jobs.get(info.id).progress < 0.05 and time.monotonic() < deadline:
    time.sleep(0.02)
print(info.id if jobs.get(info.id).state == "running" else "not running", flush=True)
time.sleep(600)
"""


def test_killed_server_process_leaves_no_running_job(tmp_path):
    """A real process runs a job and is SIGKILLed; the next start fails the job with the reason at once."""
    with sqlite_database(tmp_path) as db:
        url = db.url
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-c", CHILD, url], stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        job_id = child.stdout.readline().strip()
        assert job_id.startswith("job_"), f"child printed {job_id!r}"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    with sqlite_database(tmp_path) as db:
        with db.engine.connect() as conn:
            assert conn.exec_driver_sql("PRAGMA integrity_check").scalar() == "ok"
        store = JobStore(db)
        before = store.get(job_id)
        assert before.state is JobState.RUNNING and before.lease_expires_at > utcnow()  # lease not expired
        jobs = JobManager(db, executor=ThreadExecutor(1))
        jobs.register("train", lambda ctx, *, seed: {})
        try:
            report = jobs.start()
        finally:
            jobs.shutdown()
        info = store.get(job_id)
        assert report.failed == [job_id] and info.state is JobState.FAILED
        assert f"process {child.pid}" in info.error and "crashed or was killed" in info.error
        assert 0.05 <= info.progress < 1 and store.count(state="running") == 0


# ------------------------------------------------------------------------------------------ task results
def test_task_result_is_written_once_per_task_id(db):
    store = JobStore(db)
    job = store.create("sweep", {})
    assert store.record_task_result(job.id, "m/A/c1/s0", {"v": 1.0})
    assert not store.record_task_result(job.id, "m/A/c1/s0", {"v": 2.0})
    assert store.task_results(job.id) == {"m/A/c1/s0": {"v": 1.0}}
    other = store.create("sweep", {})
    assert store.record_task_result(other.id, "m/A/c1/s0", {"v": 3.0})  # unique per job, not globally


def test_fan_out_resumes_without_rerunning_written_tasks(manager):
    calls = []

    def counted(*, seed, n):
        calls.append(seed)
        return seeded_sum(seed=seed, n=n)

    def fan(ctx, *, seeds):
        return ctx.map_tasks(counted, {f"s{s}": {"seed": s} for s in seeds}, shared={"n": 100})

    manager.register("fan", fan, idempotent=True)
    # A previous attempt already wrote two results (one deliberately different, to prove it is kept).
    job = manager.store.create("fan", {"seeds": [0, 1, 2, 3, 4]}, idempotent=True)
    manager.store.record_task_result(job.id, "s0", seeded_sum(seed=0, n=100))
    manager.store.record_task_result(job.id, "s1", {"seed": 1, "sum": 123.0})
    manager.start()
    info = manager.wait(job.id, timeout_s=10)
    assert info.state is JobState.SUCCEEDED
    assert sorted(calls) == [2, 3, 4]
    assert info.result["s1"]["sum"] == 123.0
    assert info.result["s3"] == seeded_sum(seed=3, n=100)  # seeds reproduce results
    assert len(manager.task_results(job.id)) == 5

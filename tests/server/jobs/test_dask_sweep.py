"""Sweeps on a real Dask cluster: a `dask scheduler` and two `dask worker` processes on 127.0.0.1.

One worker is SIGKILLed while it runs a task; Dask reschedules that task on the other worker and every
result still arrives, and is stored, exactly once. Also checks the embedded LocalCluster default.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from sqlalchemy import func, select

from server.db.models.job import JobTaskResult
from server.jobs import DaskExecutor, JobManager, JobState
from tests.server.jobs.sweep_tasks import seeded_run
from tests.server.jobs_db import sqlite_database
from tests.wait import wait_until

pytestmark = [pytest.mark.dask, pytest.mark.xdist_group("dask")]

ROOT = Path(__file__).resolve().parents[3]
DASK = Path(sys.executable).with_name("dask")
N_TASKS = 24
TASK_DELAY_S = 0.4
STARTUP_TIMEOUT_S = 60


class Processes:
    """Started subprocesses, each in its own session; :meth:`kill_all` SIGKILLs their groups."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: list[subprocess.Popen] = []

    def start(self, name: str, *args: str) -> subprocess.Popen:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        # The child keeps its own copy of the descriptor; ours closes when the block ends.
        with open(self.log_dir / f"{name}.log", "w") as log:
            proc = subprocess.Popen(
                [str(DASK), *args], stdout=log, stderr=subprocess.STDOUT, env=env, cwd=ROOT, start_new_session=True
            )
        self.procs.append(proc)
        return proc

    @staticmethod
    def kill(proc: subprocess.Popen) -> None:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)

    def kill_all(self) -> None:
        for proc in self.procs:
            self.kill(proc)


@pytest.fixture
def cluster(tmp_path):
    """(scheduler address, {worker name: Popen}) of a fresh loopback cluster; killed afterwards."""
    procs = Processes(tmp_path)
    scheduler_file = tmp_path / "scheduler.json"
    try:
        procs.start(
            "scheduler",
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(scheduler_file),
        )
        wait_until(scheduler_file.exists, timeout_s=STARTUP_TIMEOUT_S, interval_s=0.1, what="the scheduler file")
        address = json.loads(scheduler_file.read_text())["address"]
        workers = {
            name: procs.start(
                name,
                "worker",
                address,
                "--host",
                "127.0.0.1",
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--name",
                name,
                "--memory-limit",
                "0",
                "--death-timeout",
                "60",
            )
            for name in ("worker-a", "worker-b")
        }
        yield address, workers
    finally:
        procs.kill_all()


def markers(marker_dir: Path) -> list[tuple[int, int]]:
    """(seed, pid) of every task execution started so far."""
    out = []
    for path in marker_dir.iterdir():
        if path.suffix != ".done":
            seed, pid, _ = path.name.split("-")
            out.append((int(seed), int(pid)))
    return out


def running_on(marker_dir: Path, pid: int, min_left_s: float) -> list[int]:
    """Seeds whose execution on ``pid`` has not finished and has at least ``min_left_s`` of its delay left.

    A result the job store has not written yet may already have left the worker, so only the task's own
    markers tell whether it is still running.
    """
    now = time.time()
    seeds = []
    for path in marker_dir.iterdir():
        if path.suffix == ".done":
            continue
        seed, marker_pid, _ = path.name.split("-")
        started_s_ago = now - path.stat().st_mtime
        if (
            int(marker_pid) == pid
            and not path.with_suffix(".done").exists()
            and started_s_ago < TASK_DELAY_S - min_left_s
        ):
            seeds.append(int(seed))
    return seeds


@pytest.mark.slow
def test_sweep_survives_a_killed_worker_and_stores_each_result_once(cluster, tmp_path):
    address, workers = cluster
    marker_dir = tmp_path / "markers"
    marker_dir.mkdir()
    executor = DaskExecutor(address, retries=0)
    executor.client().wait_for_workers(2, timeout=STARTUP_TIMEOUT_S)
    victim, survivor = workers["worker-a"], workers["worker-b"]

    def sweep(ctx, *, seeds):
        tasks = {f"run/s{seed}": {"seed": seed} for seed in seeds}
        return ctx.map_tasks(
            seeded_run, tasks, shared={"n": 1000, "delay_s": TASK_DELAY_S, "marker_dir": str(marker_dir)}
        )

    with sqlite_database(tmp_path) as db:
        jobs = JobManager(db, executor=executor, heartbeat_s=0.5, lease_s=30)
        jobs.register("sweep", sweep, idempotent=True)
        jobs.start()
        try:
            job = jobs.submit("sweep", {"seeds": list(range(N_TASKS))})

            def victim_busy() -> list[int] | None:
                assert not jobs.get(job.id).terminal, "the sweep ended before the victim was killed"
                done = {r["seed"] for r in jobs.store.task_results(job.id).values()}
                pending = running_on(marker_dir, victim.pid, min_left_s=0.2)
                return pending[:1] if len(done) >= 3 and pending else None

            (in_flight,) = wait_until(victim_busy, timeout_s=60, interval_s=0.02, what="the victim to run a task")
            Processes.kill(victim)  # SIGKILL while the victim runs task `in_flight`
            info = jobs.wait(job.id, timeout_s=90)
        finally:
            jobs.shutdown()

        assert info.state is JobState.SUCCEEDED, info.error
        results = jobs.store.task_results(job.id)
        assert sorted(results) == sorted(f"run/s{seed}" for seed in range(N_TASKS))
        with db.read() as session:
            rows = session.scalar(select(func.count()).select_from(JobTaskResult).where(JobTaskResult.job_id == job.id))
        assert rows == N_TASKS
        for seed in range(N_TASKS):
            expected = seeded_run(seed=seed, n=1000)["value"]
            assert results[f"run/s{seed}"]["value"] == expected  # reproducible from the seed alone
        # The task killed in flight was rerun by the survivor, and its result is the survivor's.
        assert (in_flight, victim.pid) in markers(marker_dir)
        assert results[f"run/s{in_flight}"]["pid"] == survivor.pid
        assert {r["pid"] for r in results.values()} == {victim.pid, survivor.pid}


def test_embedded_local_cluster_starts_lazily_on_loopback(tmp_path):
    executor = DaskExecutor(n_workers=2, threads_per_worker=1, memory_limit="500MiB")
    shape = {}
    listening: list[str] = []

    def one(ctx, *, seed):
        result = ctx.run_task(seeded_run, seed=seed, n=50)
        shape.update(executor.client().scheduler_info(n_workers=-1))
        pids = {os.getpid(), *(p.pid for p in psutil.Process().children(recursive=True))}
        listening.extend(
            c.laddr.ip for c in psutil.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN and c.pid in pids
        )
        return result

    try:
        with sqlite_database(tmp_path) as db:
            jobs = JobManager(db, executor=executor, heartbeat_s=0.5, lease_s=30)
            jobs.register("one", one)
            jobs.start()
            assert not executor.started  # nothing started before the first task
            try:
                info = jobs.wait(jobs.submit("one", {"seed": 7}).id, timeout_s=STARTUP_TIMEOUT_S)
            finally:
                jobs.shutdown(wait_s=1)  # closes the client and the cluster
        assert not executor.started
        assert info.state is JobState.SUCCEEDED, info.error
        assert info.result["value"] == seeded_run(seed=7, n=50)["value"]
        assert info.result["pid"] != os.getpid()  # ran in a worker process
        assert shape["address"].startswith("tcp://127.0.0.1:")
        workers = shape["workers"]
        assert len(workers) == 2 and all(w["nthreads"] == 1 for w in workers.values())
        assert all(address.startswith("tcp://127.0.0.1:") for address in workers)
        assert listening and all(ip == "127.0.0.1" for ip in listening)  # nothing beyond loopback
    finally:
        executor.close()

"""``run_tasks``: results in order, and an interrupt stops the fan-out at once (no worker left running)."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from server.workflows import parallel
from server.workflows.parallel import run_tasks


@pytest.fixture
def spawned(monkeypatch):
    """Every worker process ``run_tasks`` creates during the test.

    Only run_tasks' own workers: ``multiprocessing.active_children()`` would also list a process another
    component of this pytest worker starts meanwhile (a Dask nanny restarting a worker, a job runner).
    """
    made: list = []
    real = parallel._TrackedSpawnContext.Process

    def recording(self, *args, **kwargs):
        process = real(self, *args, **kwargs)
        made.append(process)
        return process

    monkeypatch.setattr(parallel._TrackedSpawnContext, "Process", recording)
    return made


def _alive(processes) -> list:
    """The started ones still running (``is_alive`` also reaps one that has exited)."""
    return [p for p in processes if p.pid is not None and p.is_alive()]


def sleep_then_square(x: int, sleep_s: float) -> int:
    time.sleep(sleep_s)
    return x * x


def test_results_come_back_in_task_order():
    tasks = [{"x": x, "sleep_s": 0.2 * (3 - x)} for x in range(4)]
    assert run_tasks(sleep_then_square, tasks, workers=2) == [0, 1, 4, 9]


def test_an_interrupt_cancels_pending_tasks_and_terminates_the_workers(spawned):
    tasks = [{"x": x, "sleep_s": 60.0} for x in range(6)]
    interrupted_at: list[float] = []

    def interrupt() -> None:
        interrupted_at.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)  # what Ctrl-C does to the parent

    timer = threading.Timer(3.0, interrupt)  # after the spawned workers have started their first tasks
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_tasks(sleep_then_square, tasks, workers=2)
    finally:
        timer.cancel()
    took = time.perf_counter() - interrupted_at[0]
    assert took < 2.0, f"run_tasks returned {took:.1f} s after the interrupt"
    assert len([p for p in spawned if p.pid is not None]) == 2, "both workers had started"
    assert _alive(spawned) == [], "a worker outlived run_tasks"


def square_and_count(x: int, counter: str) -> int:
    with open(counter, "a") as f:
        f.write(f"{x}\n")
    return x * x


@pytest.mark.parametrize("workers", [1, 2])
def test_a_log_returns_logged_results_and_runs_only_the_rest(tmp_path, workers):
    from server.workflows.task_log import TaskLog

    counter = tmp_path / "calls"
    tasks = [{"x": x, "counter": str(counter)} for x in range(4)]
    log = TaskLog(tmp_path / "log.jsonl")
    assert run_tasks(square_and_count, tasks[:2], workers=workers, store=log) == [0, 1]
    assert run_tasks(square_and_count, tasks, workers=workers, store=log) == [0, 1, 4, 9]
    assert sorted(counter.read_text().split()) == ["0", "1", "2", "3"]  # each task ran once
    assert len(log.entries()) == 4


def test_an_interrupt_while_a_worker_is_being_started_leaves_no_worker(monkeypatch, spawned):
    """Ctrl-C between a worker's start and the executor registering it (CI hit this window once)."""
    from concurrent.futures import ProcessPoolExecutor

    real_spawn = ProcessPoolExecutor._spawn_process

    def spawn_then_interrupt(self):
        known = set(self._processes)
        real_spawn(self)
        if known:  # the second worker: started, and the interrupt comes before the executor records it
            (new_pid,) = set(self._processes) - known
            del self._processes[new_pid]
            raise KeyboardInterrupt

    monkeypatch.setattr(ProcessPoolExecutor, "_spawn_process", spawn_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_tasks(sleep_then_square, [{"x": x, "sleep_s": 60.0} for x in range(4)], workers=2)
    assert len([p for p in spawned if p.pid is not None]) == 2, "both workers had started"
    assert _alive(spawned) == [], "a worker outlived run_tasks"

"""The live cell runner with a real Episode: frames flow, tasks replace each other, failures do not kill it,
and every submitted task's future reports how it ended."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS
from sim.episode import Command, Episode
from tests.wait import wait_until
from web.cell_runner import CellRunner, IdleTask


@pytest.fixture
def runner():
    runner = CellRunner(Episode(get_line("A"), PAPER_CONDITIONS[1], seed=0), frame_rate_hz=30.0)
    yield runner
    runner.stop()


class CountingTask:
    """Advances the line a fixed number of steps as fast as possible, then returns."""

    name = "count"
    rate_factor = None

    def __init__(self, steps: int) -> None:
        self.steps, self.done_steps, self.stopped = steps, 0, False

    def run(self, cell) -> None:
        for _ in range(self.steps):
            obs = cell.episode.step(Command())
            self.done_steps += 1
            if not cell.tick(obs):
                self.stopped = True
                return
        cell.remember(obs)


class FailingTask:
    name = "fail"

    def run(self, cell) -> None:
        raise RuntimeError("boom")


def test_idle_cell_publishes_frames_of_the_episode(runner):
    frames = []
    runner.on_frame(lambda frame, model: frames.append((frame, model)))
    runner.start()
    wait_until(lambda: len(frames) >= 3, timeout_s=30, what="three frames")
    frame, model = frames[-1]
    assert model is runner.episode.model
    assert frame.body_pos_m.shape == (model.nbody, 3) and frame.body_quat.shape == (model.nbody, 4)
    assert frame.line_vertices_m.shape[1] == 3 and frame.wrench.shape == (6,)
    assert runner.current_task == "idle"


def test_a_task_runs_to_completion_then_the_cell_idles(runner):
    runner.start()
    task = CountingTask(300)
    assert runner.submit(task).result(timeout=30) is None
    assert task.done_steps == 300 and not task.stopped
    wait_until(lambda: runner.current_task == "idle", timeout_s=30, what="the idle hold")
    assert runner.last_observation is not None and runner.last_observation.time_s > 0.25


def test_submitting_a_task_stops_the_running_one(runner):
    runner.start()
    long_task = CountingTask(10**7)
    long_done = runner.submit(long_task)
    wait_until(lambda: long_task.done_steps > 10, timeout_s=30, what="the long task to step")
    short = CountingTask(5)
    short_done = runner.submit(short)
    long_done.result(timeout=30)  # it ended (its tick said stop), it did not fail
    short_done.result(timeout=30)
    assert long_task.stopped and long_task.done_steps < long_task.steps and short.done_steps == 5


def test_a_failing_task_reports_its_error_and_leaves_the_cell_running(runner):
    runner.start()
    failed = runner.submit(FailingTask())
    with pytest.raises(RuntimeError, match="boom"):
        failed.result(timeout=30)
    after = CountingTask(20)
    runner.submit(after).result(timeout=30)
    assert after.done_steps == 20


def test_a_task_replaced_before_it_starts_is_cancelled_and_never_runs(runner):
    first, second = CountingTask(5), CountingTask(5)
    first_done = runner.submit(first)  # the physics thread is not running yet: nothing starts
    second_done = runner.submit(second)
    assert first_done.cancelled()
    runner.start()
    second_done.result(timeout=30)
    assert first.done_steps == 0 and second.done_steps == 5


def test_a_task_submitted_after_stop_is_cancelled(runner):
    runner.start()
    runner.stop()
    assert runner.submit(CountingTask(5)).cancelled()


def test_idle_reset_to_a_new_condition_rebuilds_the_model_and_frames_follow(runner):
    models = []
    seen = threading.Event()
    first = runner.episode.model

    def listener(frame, model):
        models.append(model)
        if model is not first:
            seen.set()

    runner.on_frame(listener)
    runner.start()
    runner.submit(IdleTask(condition=PAPER_CONDITIONS[2]))
    assert seen.wait(30), "no frame of the rebuilt model"
    expected = np.radians(PAPER_CONDITIONS[2].sleeve_roll_deg)
    assert np.isclose(runner.last_observation.sleeve_roll_rad, expected, atol=np.radians(1.0))


def test_stop_ends_both_threads(runner):
    runner.start()
    runner.stop()
    assert not runner._physics.is_alive() and not runner._display.is_alive()

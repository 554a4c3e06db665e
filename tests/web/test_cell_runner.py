"""The live cell runner with a real Episode: frames flow, jobs replace each other, failures do not kill it."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS
from sim.episode import Command, Episode
from tests.wait import wait_until
from web.cell_runner import CellRunner, IdleJob


@pytest.fixture
def runner():
    runner = CellRunner(Episode(get_line("A"), PAPER_CONDITIONS[1], seed=0), frame_rate_hz=30.0)
    yield runner
    runner.stop()


class CountingJob:
    """Advances the line a fixed number of steps as fast as possible, then returns."""

    name = "count"
    rate_factor = None

    def __init__(self, steps: int) -> None:
        self.steps, self.done_steps, self.stopped = steps, 0, False

    def run(self, ctx) -> None:
        for _ in range(self.steps):
            obs = ctx.episode.step(Command())
            self.done_steps += 1
            if not ctx.tick(obs):
                self.stopped = True
                return
        ctx.remember(obs)


class FailingJob:
    name = "fail"

    def run(self, ctx) -> None:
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
    assert runner.current_job == "idle"


def test_a_job_runs_to_completion_then_the_cell_idles(runner):
    runner.start()
    job = CountingJob(300)
    runner.submit(job)
    wait_until(lambda: job.done_steps == 300 and runner.current_job == "idle", timeout_s=30, what="the job")
    assert not job.stopped
    assert runner.last_observation is not None and runner.last_observation.time_s > 0.25


def test_submitting_a_job_stops_the_running_one(runner):
    runner.start()
    long_job = CountingJob(10**7)
    runner.submit(long_job)
    wait_until(lambda: long_job.done_steps > 10, timeout_s=30, what="the long job to step")
    short = CountingJob(5)
    runner.submit(short)
    wait_until(lambda: short.done_steps == 5, timeout_s=30, what="the replacement job")
    assert long_job.stopped


def test_a_failing_job_leaves_the_cell_running(runner):
    runner.start()
    runner.submit(FailingJob())
    after = CountingJob(20)
    runner.submit(after)
    wait_until(lambda: after.done_steps == 20, timeout_s=30, what="the job after the failure")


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
    runner.submit(IdleJob(condition=PAPER_CONDITIONS[2]))
    assert seen.wait(30), "no frame of the rebuilt model"
    expected = np.radians(PAPER_CONDITIONS[2].sleeve_roll_deg)
    assert np.isclose(runner.last_observation.sleeve_roll_rad, expected, atol=np.radians(1.0))


def test_stop_ends_both_threads(runner):
    runner.start()
    runner.stop()
    assert not runner._physics.is_alive() and not runner._display.is_alive()

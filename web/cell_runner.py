"""The live cell: one Episode stepped at 1 kHz in a background thread, drawn at the display rate.

The physics thread runs one :class:`CellTask` at a time (idle hold, a probe take, an autonomous
insertion). A task steps the episode itself and calls :meth:`CellContext.tick` after every control step;
``tick`` paces simulated time to wall time with :class:`sim.pacing.RealtimePacer` (or not at all when
the task asks for "as fast as possible") and, at most ``frame_rate_hz`` times per wall second, copies the
drawable state into a :class:`web.scene.CellFrame`. A separate display thread hands the newest frame to
the listeners (scene, plots), so a slow browser never slows the physics and the physics never waits
for the network. When a task ends the runner returns to the idle hold of the same episode.
:meth:`CellRunner.submit` returns a :class:`concurrent.futures.Future` that completes when the task's
``run`` has returned (or raised), so callers wait on the task itself, not on what it displays.
(A "task" here is physics-thread work; the server's durable, stored units of work are "jobs".)
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from sim.conditions import InitialCondition
from sim.discrete_event import Decision
from sim.episode import Command, Episode, Observation
from sim.line_type import LineType
from sim.pacing import RealtimePacer
from web.scene import CellFrame

_log = logging.getLogger(__name__)

#: Steps between two pacing sleeps: sleeping every 1 ms step costs a context switch each, and on a
#: loaded machine every wake-up can come late; 4 ms batches keep sim time within 4 ms of wall time.
PACE_EVERY_STEPS = 4

FrameListener = Callable[[CellFrame, mujoco.MjModel], None]


class CellTask(Protocol):
    """Work for the physics thread. ``run`` returns when done or when ``cell.tick`` returns False.

    A task may have a ``rate_factor`` attribute: simulated s per wall s (default 1.0; None = unpaced).
    """

    name: str

    def run(self, cell: CellContext) -> None: ...


@dataclass
class RunnerStats:
    """Counters since the runner started (benchmarks take differences over a wall-clock interval).

    Attributes:
        sim_time_s: simulated time stepped by all tasks, s.
        steps: control steps; frames: frames handed to the display listeners (scene updates).
        pace_dropped_s: wall seconds the pacer gave up after stalls (``RealtimePacer.dropped_s``).
    """

    sim_time_s: float = 0.0
    steps: int = 0
    frames: int = 0
    pace_dropped_s: float = 0.0


class CellContext:
    """What a task sees of the runner: the episode, ``tick`` after each step, and a stop flag."""

    def __init__(self, runner: CellRunner, *, rate_factor: float | None) -> None:
        self._runner = runner
        self._pacer = RealtimePacer(rate_factor) if rate_factor is not None else None
        self._task_time_s = 0.0
        self._next_frame_wall = 0.0
        self._unpaced_steps = 0
        self.contact_label = "—"
        #: The task's last discrete-event decision (shown with the frame that carries it).
        self.decision: Decision | None = None
        self._start_tip_m: np.ndarray | None = None

    @property
    def episode(self) -> Episode:
        return self._runner.episode

    def should_stop(self) -> bool:
        return self._runner._stop_task.is_set()

    def tick(self, observation: Observation) -> bool:
        """Account one control step; publish a frame when due; pace. False when the task must end."""
        runner = self._runner
        self._task_time_s += runner.episode.timestep_s
        now = time.perf_counter()
        runner.stats.steps += 1
        runner.stats.sim_time_s += runner.episode.timestep_s
        if now >= self._next_frame_wall:
            # Fixed schedule (not "now + period") so step granularity does not lower the frame rate.
            period = 1.0 / runner.frame_rate_hz
            self._next_frame_wall = max(self._next_frame_wall + period, now - period)
            runner._publish(self._capture(observation))
        self._unpaced_steps += 1
        if self._pacer is not None and self._unpaced_steps >= PACE_EVERY_STEPS:
            self._unpaced_steps = 0
            dropped_s = self._pacer.dropped_s
            self._pacer.wait(self._task_time_s)
            runner.stats.pace_dropped_s += self._pacer.dropped_s - dropped_s
        return not runner._stop_task.is_set()

    def remember(self, observation: Observation) -> None:
        """Leave the task's last observation so the idle hold continues from it."""
        self._runner.remember(observation)

    def publish(self, observation: Observation) -> None:
        """Publish a frame now (after a reset, or from a task that does not step)."""
        self._runner._publish(self._capture(observation))

    def _capture(self, observation: Observation) -> CellFrame:
        episode = self._runner.episode
        if self._start_tip_m is None:
            self._start_tip_m = np.array(observation.tip_pos_m, dtype=float)
        offset = np.asarray(observation.line_offset_m, dtype=float)
        commanded = np.array(
            [self._start_tip_m[0] + offset[0], observation.tip_pos_m[1], self._start_tip_m[2] + offset[2]]
        )
        return CellFrame.capture(
            episode.data,
            episode.line_vertices_m(),
            observation.wrench,
            insertion_depth_m=observation.insertion_depth_m,
            sleeve_length_m=observation.sleeve_length_m,
            contact_label=self.contact_label,
            time_s=float(observation.time_s),  # the episode's clock: the one every view and result shows
            tip_pos_m=observation.tip_pos_m,
            line_offset_m=offset,
            commanded_tip_m=commanded,
            sleeve_roll_rad=float(observation.sleeve_roll_rad),
            decision=self.decision,
        )


class IdleTask:
    """Hold the line still (no advance) at the current sleeve roll, in real time, until replaced.

    With ``line`` or ``condition`` the episode is first reset to them (tip at the sleeve entrance);
    otherwise the hold continues from ``observation`` (or from a fresh reset when there is none).
    """

    name = "idle"

    def __init__(
        self,
        observation: Observation | None = None,
        *,
        line: LineType | None = None,
        condition: InitialCondition | None = None,
    ) -> None:
        self._observation = observation
        self._reset = (line, condition) if (line is not None or condition is not None) else None

    def run(self, cell: CellContext) -> None:
        if self._reset is not None or self._observation is None:
            line, condition = self._reset or (None, None)
            obs = cell.episode.reset(line=line, condition=condition)
        else:
            obs = self._observation
        cell.contact_label = "—"
        cell.remember(obs)
        cell.publish(obs)
        hold = hold_command(obs)
        while not cell.should_stop():
            if cell.episode.done:
                # A finished episode is shown frozen; re-publish so late browsers still see it.
                cell.publish(obs)
                time.sleep(0.1)
                continue
            obs = cell.episode.step(hold)
            if not cell.tick(obs):
                break


class CellRunner:
    """Owns the live :class:`Episode`, its physics thread and its display thread.

    Args:
        episode: the cell to step (its model/data are read by the display thread only via frames).
        frame_rate_hz: frames handed to the listeners per wall second (>= 30 for a fluid view).
    """

    def __init__(self, episode: Episode, *, frame_rate_hz: float = 32.0) -> None:
        self.episode = episode
        self.frame_rate_hz = float(frame_rate_hz)
        self.stats = RunnerStats()
        self._listeners: list[FrameListener] = []
        self._next: tuple[CellTask, Future[None]] | None = None
        self._next_lock = threading.Lock()
        self._stop_task = threading.Event()
        self._closing = False
        self._current: CellTask | None = None
        self._last_obs: Observation | None = None
        self._frame: tuple[CellFrame, mujoco.MjModel] | None = None
        self._frame_cv = threading.Condition()
        self._physics = threading.Thread(target=self._physics_loop, name="cell-physics", daemon=True)
        self._display = threading.Thread(target=self._display_loop, name="cell-display", daemon=True)

    # ---- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> None:
        self._physics.start()
        self._display.start()

    def stop(self) -> None:
        """End the current task, both threads, and wait for them (a task not started yet is cancelled)."""
        with self._next_lock:
            self._closing = True
            self._cancel_next()
            self._stop_task.set()
        with self._frame_cv:
            self._frame_cv.notify_all()
        for thread in (self._physics, self._display):
            if thread.is_alive():
                thread.join(timeout=10.0)

    def on_frame(self, listener: FrameListener) -> None:
        """``listener(frame, model)`` on the display thread for every published frame."""
        self._listeners.append(listener)

    # ---- tasks --------------------------------------------------------------------------------------
    @property
    def current_task(self) -> str:
        task = self._current
        return task.name if task is not None else "stopped"

    def submit(self, task: CellTask) -> Future[None]:
        """Run ``task`` next, ending the current one (its ``tick`` returns False).

        Returns a future that completes when ``task.run`` returns; it holds the exception ``run`` raised,
        and is cancelled when the task never starts (replaced by a newer one first, or the runner stopped).
        """
        done: Future[None] = Future()
        with self._next_lock:
            if self._closing:
                done.cancel()
                return done
            self._cancel_next()
            self._next = (task, done)
            self._stop_task.set()
        return done

    def _cancel_next(self) -> None:
        if self._next is not None:
            self._next[1].cancel()
            self._next = None

    def _physics_loop(self) -> None:
        while True:
            with self._next_lock:
                if self._closing:
                    return
                task: CellTask
                done: Future[None] | None
                task, done = IdleTask(self._last_obs), None
                if self._next is not None:
                    (queued, future), self._next = self._next, None
                    if future.set_running_or_notify_cancel():  # False: the caller cancelled it, it never runs
                        task, done = queued, future
                self._stop_task.clear()
                self._current = task
            try:
                task.run(CellContext(self, rate_factor=getattr(task, "rate_factor", 1.0)))
            except Exception as exc:  # the task reports its own failure; the cell must keep running for everyone
                _log.exception("cell task %s failed", task.name)
                if done is not None:
                    done.set_exception(exc)
            else:
                if done is not None:
                    done.set_result(None)
            finally:
                self._current = None

    def remember(self, observation: Observation) -> None:
        """Tasks leave their last observation here so the idle hold continues from it."""
        self._last_obs = observation

    @property
    def last_observation(self) -> Observation | None:
        return self._last_obs

    # ---- frames -------------------------------------------------------------------------------------
    def _publish(self, frame: CellFrame) -> None:
        with self._frame_cv:
            self._frame = (frame, self.episode.model)
            self._frame_cv.notify_all()

    def _display_loop(self) -> None:
        while True:
            with self._frame_cv:
                while self._frame is None and not self._closing:
                    self._frame_cv.wait(timeout=0.5)
                if self._closing or self._frame is None:
                    return
                frame, model = self._frame
                self._frame = None
            self.stats.frames += 1
            for listener in list(self._listeners):
                try:
                    listener(frame, model)
                except Exception:  # a drawing bug must not freeze the view for everyone
                    _log.exception("frame listener %r failed", listener)


def hold_command(observation: Observation) -> Command:
    """A command that keeps what ``observation`` shows applied, without advancing."""
    x, y, z = (float(v) for v in np.asarray(observation.line_offset_m))
    return Command(
        line_offset_m=(x, y, z),
        sleeve_roll_rad=float(observation.sleeve_roll_rad),
        advance=False,
    )

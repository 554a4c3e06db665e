"""One human-probe take in the live cell: countdown, then a case recorded by :func:`sim.recorder.record_loop`.

The operator's keys set a push direction per axis (x, z ∈ {−1, 0, +1}); :class:`OperatorInput` turns
that into a smooth commanded line-centre offset (first-order approach to ``direction · push_amplitude_mm``
so a key press is a hand push, not a step) and is the recorder's :class:`sim.recorder.Operator`.
:class:`ProbeTake` runs the same recorder as the scripted probe (takes re-seated at the entrance,
windows per take, label audit; take ``k`` seeded ``seed + k``), streaming rows to a :class:`TakeSink` in
chunks while recording; a take that is stopped (operator released control, browser closed) is aborted in
the sink, never finished.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.episode import Command, Observation
from sim.line_type import LineType
from sim.protocol import ProbeCase, ProbeProtocol
from sim.recorder import Operator, ProbeRecording, RecordingIncomplete, record_loop
from sim.scripted_operator import ScriptedOperator
from web.cell_runner import CellContext

#: Time constant of the operator push approaching its target, s (a hand, not a step).
PUSH_TIME_CONSTANT_S = 0.25
#: A case is shown "flagged" when more than this share of its samples fails the label audit.
FLAGGED_SHARE = 0.25


class OperatorInput:
    """Push directions set from the browser (any thread) and the smoothed offset read by physics.

    Attributes:
        amplitude_m: offset reached when a direction is held, m (the protocol's push amplitude).
        step_s: the control period one :meth:`command` advances the hand by, s (the take sets it from
            the episode).
    """

    def __init__(self, amplitude_m: float, *, step_s: float = 0.001) -> None:
        self.amplitude_m = float(amplitude_m)
        self.step_s = float(step_s)
        self._roll_rad = 0.0
        self._target_m = np.zeros(2)
        self._offset_m = np.zeros(2)
        self._lock = threading.Lock()
        self.changed_at: float | None = None
        self.moved_at: float | None = None

    @property
    def direction(self) -> tuple[int, int]:
        """Sign of the commanded push per axis (x, z): −1, 0 or +1."""
        with self._lock:
            return int(np.sign(self._target_m[0])), int(np.sign(self._target_m[1]))

    @property
    def target_mm(self) -> tuple[float, float]:
        """The offset the hand moves toward, (x, z) in mm."""
        with self._lock:
            return float(self._target_m[0] * 1000.0), float(self._target_m[1] * 1000.0)

    @property
    def offset_mm(self) -> tuple[float, float]:
        """The commanded (smoothed) offset of the last step, (x, z) in mm."""
        return float(self._offset_m[0] * 1000.0), float(self._offset_m[1] * 1000.0)

    def set_axis(self, axis: str, sign: int) -> None:
        """Set the push on ``axis`` ("x" or "z") to ``sign`` (−1, 0, +1) times the amplitude."""
        if axis not in ("x", "z") or sign not in (-1, 0, 1):
            raise ValueError(f"axis must be 'x' or 'z' and sign -1, 0 or 1, got {axis!r}, {sign!r}")
        self._set_target(0 if axis == "x" else 1, sign * self.amplitude_m)

    def set_offset_mm(self, axis: str, offset_mm: float) -> None:
        """Analog input (slider, gizmo): the hand moves ``axis`` toward ``offset_mm`` (within ± amplitude).

        Raises:
            ValueError: ``axis`` is not "x"/"z", or ``offset_mm`` is not finite or beyond the amplitude.
        """
        limit_mm = self.amplitude_m * 1000.0
        if axis not in ("x", "z") or not math.isfinite(offset_mm) or abs(offset_mm) > limit_mm + 1e-9:
            raise ValueError(f"axis must be 'x' or 'z' and offset_mm within ±{limit_mm:g}, got {axis!r}, {offset_mm!r}")
        self._set_target(0 if axis == "x" else 1, float(offset_mm) / 1000.0)

    def _set_target(self, index: int, target_m: float) -> None:
        with self._lock:
            if self._target_m[index] != target_m:
                self._target_m[index] = target_m
                self.changed_at = time.perf_counter()
                self.moved_at = None

    def toggle_axis(self, axis: str, sign: int) -> None:
        """Hotkey behaviour: a key pushes its full amplitude in its direction; pressing it again returns to
        hold (after a slider set part of that push, the key gives the full push)."""
        with self._lock:
            current_m = float(self._target_m[0 if axis == "x" else 1])
        self.set_axis(axis, 0 if current_m == sign * self.amplitude_m else sign)

    def restart(self) -> None:
        """The line was re-seated: the hand starts again from zero offset (directions kept)."""
        self._offset_m[:] = 0.0

    def advance(self, dt_s: float) -> np.ndarray:
        """Move the offset one step ``dt_s`` toward the target; returns (x, z) offset in m."""
        with self._lock:
            target = self._target_m.copy()
        if self.changed_at is not None and self.moved_at is None:
            # First physics step that applies the new direction: the end of keypress-to-motion latency.
            self.moved_at = time.perf_counter()
        self._offset_m += (target - self._offset_m) * (1.0 - math.exp(-dt_s / PUSH_TIME_CONSTANT_S))
        return self._offset_m.copy()

    def begin_take(self, case: ProbeCase) -> None:
        """A take of ``case`` starts (the line is at the entrance): hold its sleeve roll, push from zero."""
        self._roll_rad = math.radians(case.sleeve_roll_deg)
        self.restart()

    def command(self, take_time_s: float, observation: Observation) -> Command:
        """The line advancing in −y, pushed by the hand's offset one :attr:`step_s` on."""
        offset = self.advance(self.step_s)
        return Command(
            line_offset_m=(float(offset[0]), 0.0, float(offset[1])), sleeve_roll_rad=self._roll_rad, advance=True
        )


class TakeSink(Protocol):
    """Where a take's 1 kHz rows go while it records (the studio's sink writes through Services)."""

    def append(self, chunk: dict[str, np.ndarray]) -> None: ...

    def finish(self, result: TakeResult) -> None: ...

    def abort(self, reason: str) -> None: ...


@dataclass(frozen=True, kw_only=True)
class TakeResult(ProbeRecording):
    """A finished studio take: the recorder's samples and audit, with the review's summary."""

    @property
    def case(self) -> int:
        """The probe case number (= :attr:`label`)."""
        return self.label

    @property
    def features(self) -> np.ndarray:
        """(m, 5) feature samples (= :attr:`X`), N and N·m."""
        return self.X

    @property
    def segments(self) -> int:
        """Takes recorded (1 + the number of re-seats)."""
        return len(self.take_ends)

    @property
    def flagged_share(self) -> float:
        return float(np.mean(self.flagged)) if len(self.flagged) else 0.0

    @property
    def status(self) -> str:
        """ "flagged" when the audit rejects more than :data:`FLAGGED_SHARE` of the samples, else "recorded"."""
        return "flagged" if self.flagged_share > FLAGGED_SHARE else "recorded"


class ProbeTake:
    """A :class:`web.cell_runner.CellTask` recording one case.

    Args:
        line: line type of the cell; case: 1..18; protocol: durations, rates, φ0, push amplitude.
        operator: who pushes: the live :class:`OperatorInput`, or any :class:`sim.recorder.Operator` (the
            scripted one); sink: receives chunks of ``chunk_s`` seconds of rows.
        countdown_s: time shown counting down, cell held at the entrance, before recording starts.
        seed: episode seed of the first take (take ``k`` uses ``seed + k``).
    """

    name = "probe"
    rate_factor = 1.0

    def __init__(
        self,
        line: LineType,
        case: int,
        *,
        protocol: ProbeProtocol,
        operator: Operator,
        sink: TakeSink,
        countdown_s: float = 3.0,
        chunk_s: float = 1.0,
        seed: int = 0,
    ) -> None:
        self.line, self.case, self.protocol = line, int(case), protocol
        self.operator, self.sink = operator, sink
        self.countdown_s, self.chunk_s, self.seed = float(countdown_s), float(chunk_s), int(seed)
        self.phase = "waiting"  # waiting → countdown → recording → done | incomplete | failed
        self.countdown_left_s = self.countdown_s
        self.recorded_s = 0.0
        self.result: TakeResult | None = None
        self.error: str | None = None

    def run(self, cell: CellContext) -> None:
        try:
            self._run(cell)
        except Exception as exc:  # shown to the operator; the runner logs it and goes back to idle
            self.phase, self.error = "failed", f"{type(exc).__name__}: {exc}"
            self.sink.abort(self.error)
            raise

    def _run(self, cell: CellContext) -> None:
        p, episode = self.protocol, cell.episode
        spec = p.case(self.case)
        cell.contact_label = f"case {self.case} — {spec.text}"
        obs = episode.reset(line=self.line, condition=p.take_condition(self.case), seed=self.seed)
        cell.publish(obs)
        self.phase = "countdown"
        hold = Command(line_offset_m=(0.0, 0.0, 0.0), sleeve_roll_rad=math.radians(spec.sleeve_roll_deg), advance=False)
        dt = episode.timestep_s
        for i in range(int(round(self.countdown_s / dt))):
            self.countdown_left_s = self.countdown_s - i * dt
            obs = episode.step(hold)
            if not cell.tick(obs):
                return self._abort(cell, obs, "stopped during the countdown")
        self.countdown_left_s = 0.0
        self.phase = "recording"
        if isinstance(self.operator, OperatorInput):
            self.operator.step_s = dt
        last = [obs]

        def tick(observation: Observation) -> bool:
            last[0] = observation
            self.recorded_s += dt
            return cell.tick(observation)

        try:
            recorded = record_loop(
                episode,
                self.line,
                spec,
                self.operator,
                protocol=p,
                take_seed=lambda take: self.seed + take,
                on_chunk=self.sink.append,
                chunk_steps=max(1, int(round(self.chunk_s / dt))),
                tick=tick,
            )
        except RecordingIncomplete as exc:  # stopped, or the cell could not fill the case
            return self._abort(cell, last[0], str(exc))
        self.result = TakeResult(**vars(recorded))
        self.sink.finish(self.result)
        self.phase = "done"
        cell.remember(last[0])

    def _abort(self, cell: CellContext, obs: Observation, reason: str) -> None:
        self.phase = "incomplete"
        self.sink.abort(reason)
        cell.remember(obs)


class ScriptedFill:
    """A :class:`web.cell_runner.CellTask` recording ``cases`` one after another with the scripted operator.

    Each case is a :class:`ProbeTake` (no countdown) driven by :class:`sim.scripted_operator.ScriptedOperator`
    seeded ``seed + case``, unpaced so the fill runs as fast as the physics allows. ``sink_for(case)``
    gives each take its sink. The fill stops at the first take that does not end ``done`` (stopped,
    failed); :attr:`done_cases` lists the cases recorded so far. ``on_end()`` is called in the physics
    thread when the fill ends, after :attr:`running` turned False and before the runner's future completes.
    """

    name = "probe-scripted"
    rate_factor = None

    def __init__(
        self,
        line: LineType,
        cases: list[int],
        *,
        protocol: ProbeProtocol,
        sink_for: Callable[[int], TakeSink],
        seed: int = 0,
        on_end: Callable[[], None] | None = None,
    ) -> None:
        self.line, self.cases, self.protocol = line, [int(c) for c in cases], protocol
        self.sink_for, self.seed, self.on_end = sink_for, int(seed), on_end
        self.take: ProbeTake | None = None
        self.done_cases: list[int] = []
        #: True until the fill has ended (False before ``on_end`` runs).
        self.running = True

    def run(self, cell: CellContext) -> None:
        try:
            self._run(cell)
        finally:
            self.running = False
            if self.on_end is not None:
                self.on_end()

    def _run(self, cell: CellContext) -> None:
        for case in self.cases:
            operator = ScriptedOperator(self.protocol, rng=self.seed + case)
            self.take = ProbeTake(
                self.line,
                case,
                protocol=self.protocol,
                operator=operator,
                sink=self.sink_for(case),
                countdown_s=0.0,
                seed=self.seed + case,
            )
            self.take.run(cell)
            if self.take.phase != "done":
                return
            self.done_cases.append(case)

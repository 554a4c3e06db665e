"""One human-probe take in the live cell: countdown, then a case recorded at 1 kHz with re-seats.

The operator's keys set a push direction per axis (x, z ∈ {−1, 0, +1}); :class:`OperatorInput` turns
that into a smooth commanded line-centre offset (minimum-jerk-like first-order approach to
``direction · push_amplitude_mm`` so a key press is a hand push, not a step). :class:`ProbeTakeJob`
follows the protocol of :mod:`sim.protocol` exactly as the scripted operator does: the sleeve held at the
case's ±φ0, the line advancing in −y, the tip re-seated at the entrance whenever
``ProbeProtocol.take_should_end`` says so, and recording until the case has its complete 15 Hz windows
(windows never straddle a re-seat). Rows go to a :class:`TakeSink` in chunks while recording; a take that
is stopped (operator released control, browser closed) is aborted in the sink, never finished.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from sim.discrete_event import FEATURE_COLUMNS
from sim.episode import Command
from sim.line_type import LineType
from sim.protocol import ProbeProtocol, sample_bounds, window_means
from web.cell_runner import CellContext

#: Time constant of the operator push approaching its target, s (a hand, not a step).
PUSH_TIME_CONSTANT_S = 0.25
#: A case is shown "flagged" when more than this share of its samples fails the label audit.
FLAGGED_SHARE = 0.25


class OperatorInput:
    """Push directions set from the browser (any thread) and the smoothed offset read by physics.

    Attributes:
        amplitude_m: offset reached when a direction is held, m (the protocol's push amplitude).
    """

    def __init__(self, amplitude_m: float) -> None:
        self.amplitude_m = float(amplitude_m)
        self._direction = np.zeros(2)
        self._offset_m = np.zeros(2)
        self._lock = threading.Lock()
        self.changed_at: float | None = None
        self.moved_at: float | None = None

    @property
    def direction(self) -> tuple[int, int]:
        with self._lock:
            return int(self._direction[0]), int(self._direction[1])

    def set_axis(self, axis: str, sign: int) -> None:
        """Set the push on ``axis`` ("x" or "z") to ``sign`` (−1, 0, +1)."""
        if axis not in ("x", "z") or sign not in (-1, 0, 1):
            raise ValueError(f"axis must be 'x' or 'z' and sign -1, 0 or 1, got {axis!r}, {sign!r}")
        with self._lock:
            index = 0 if axis == "x" else 1
            if self._direction[index] != sign:
                self._direction[index] = sign
                self.changed_at = time.perf_counter()
                self.moved_at = None

    def toggle_axis(self, axis: str, sign: int) -> None:
        """Hotkey behaviour: a key pushes in its direction; pressing it again returns to hold."""
        current = self.direction[0 if axis == "x" else 1]
        self.set_axis(axis, 0 if current == sign else sign)

    def restart(self) -> None:
        """The line was re-seated: the hand starts again from zero offset (directions kept)."""
        self._offset_m[:] = 0.0

    def advance(self, dt_s: float) -> np.ndarray:
        """Move the offset one step ``dt_s`` toward the target; returns (x, z) offset in m."""
        with self._lock:
            target = self._direction * self.amplitude_m
        if self.changed_at is not None and self.moved_at is None:
            # First physics step that applies the new direction: the end of keypress-to-motion latency.
            self.moved_at = time.perf_counter()
        self._offset_m += (target - self._offset_m) * (1.0 - math.exp(-dt_s / PUSH_TIME_CONSTANT_S))
        return self._offset_m.copy()


class TakeSink(Protocol):
    """Where a take's 1 kHz rows go while it records (the studio's sink writes through Services)."""

    def append(self, chunk: dict[str, np.ndarray]) -> None: ...

    def finish(self, result: TakeResult) -> None: ...

    def abort(self, reason: str) -> None: ...


@dataclass
class TakeResult:
    """Feature samples and audit of a finished take (one row per complete 15 Hz window).

    Attributes:
        case: probe case 1..18.
        features: (m, 5) window means of Fx, Fy, Fz [N], Mx, Mz [N·m].
        time_s: (m,) time of each window's last step within the recording, s.
        motion_mm: (m, 2) window means of the commanded line offset (x, z), mm.
        roll_deg: (m,) window means of the commanded sleeve roll, degrees.
        flagged: (m,) label-audit flags; reasons: one text per sample ("" when fine).
        n_steps: 1 kHz rows recorded; segments: number of re-seated takes inside the case.
    """

    case: int
    features: np.ndarray
    time_s: np.ndarray
    motion_mm: np.ndarray
    roll_deg: np.ndarray
    flagged: np.ndarray
    reasons: tuple[str, ...]
    n_steps: int
    segments: int

    @property
    def flagged_share(self) -> float:
        return float(np.mean(self.flagged)) if len(self.flagged) else 0.0

    @property
    def status(self) -> str:
        """ "flagged" when the audit rejects more than :data:`FLAGGED_SHARE` of the samples, else "recorded"."""
        return "flagged" if self.flagged_share > FLAGGED_SHARE else "recorded"


@dataclass
class _Rows:
    """Preallocated 1 kHz buffers of one take; ``n`` rows are valid."""

    capacity: int
    n: int = 0
    columns: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        shapes = {
            "time_s": (),
            "wrench": (6,),
            "line_offset_m": (3,),
            "sleeve_roll_rad": (),
            "tip_pos_m": (3,),
            "insertion_depth_m": (),
            "segment": (),
        }
        self.columns = {
            name: np.zeros((self.capacity,) + shape, dtype=np.int64 if name == "segment" else float)
            for name, shape in shapes.items()
        }

    def slice(self, start: int, stop: int) -> dict[str, np.ndarray]:
        return {name: col[start:stop].copy() for name, col in self.columns.items()}


class ProbeTakeJob:
    """A :class:`web.cell_runner.CellJob` recording one case.

    Args:
        line: line type of the cell; case: 1..18; protocol: durations, rates, φ0, push amplitude.
        operator: the live push directions; sink: receives chunks of ``chunk_s`` seconds of rows.
        countdown_s: time shown counting down, cell held at the entrance, before recording starts.
        seed: episode seed (each re-seat uses ``seed + segment``).
    """

    name = "probe"
    rate_factor = 1.0

    def __init__(
        self,
        line: LineType,
        case: int,
        *,
        protocol: ProbeProtocol,
        operator: OperatorInput,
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

    def run(self, ctx: CellContext) -> None:
        try:
            self._run(ctx)
        except Exception as exc:  # shown to the operator; the runner logs it and goes back to idle
            self.phase, self.error = "failed", f"{type(exc).__name__}: {exc}"
            self.sink.abort(self.error)
            raise

    def _run(self, ctx: CellContext) -> None:
        p, episode = self.protocol, ctx.episode
        spec = p.case(self.case)
        condition = p.take_condition(self.case)
        roll_rad = math.radians(spec.sleeve_roll_deg)
        ctx.contact_label = f"case {self.case} — {spec.text}"
        obs = episode.reset(line=self.line, condition=condition, seed=self.seed)
        ctx.publish(obs)
        self.phase = "countdown"
        hold = Command(line_offset_m=(0.0, 0.0, 0.0), sleeve_roll_rad=roll_rad, advance=False)
        dt = episode.timestep_s
        for i in range(int(round(self.countdown_s / dt))):
            self.countdown_left_s = self.countdown_s - i * dt
            obs = episode.step(hold)
            if not ctx.tick(obs):
                return self._abort(ctx, obs, "stopped during the countdown")
        self.countdown_left_s = 0.0
        self.phase = "recording"
        ratio = p.stream_rate_hz / p.sample_rate_hz
        target_windows = p.samples_per_case
        rows = _Rows(capacity=int(math.ceil(target_windows * ratio * 1.5)) + int(p.stream_rate_hz * p.max_take_s))
        columns = rows.columns
        segment, segment_start, windows_closed, flushed = 0, 0, 0, 0
        chunk_steps = max(1, int(round(self.chunk_s / dt)))
        self.operator.restart()
        obs = episode.reset(line=None, condition=condition, seed=self.seed)
        take_time_s = 0.0
        while True:
            offset = self.operator.advance(dt)
            command = Command(
                line_offset_m=(float(offset[0]), 0.0, float(offset[1])), sleeve_roll_rad=roll_rad, advance=True
            )
            obs = episode.step(command)
            i = rows.n
            columns["time_s"][i] = i * dt
            columns["wrench"][i] = obs.wrench
            columns["line_offset_m"][i] = command.line_offset_m
            columns["sleeve_roll_rad"][i] = roll_rad
            columns["tip_pos_m"][i] = obs.tip_pos_m
            columns["insertion_depth_m"][i] = obs.insertion_depth_m
            columns["segment"][i] = segment
            rows.n += 1
            take_time_s += dt
            self.recorded_s = rows.n * dt
            current_windows = int(math.floor((rows.n - segment_start) / ratio + 1e-9))
            if windows_closed + current_windows >= target_windows:
                break
            if p.take_should_end(
                take_time_s=take_time_s,
                insertion_depth_m=obs.insertion_depth_m,
                sleeve_length_m=obs.sleeve_length_m,
                event=obs.event,
            ):
                windows_closed += current_windows
                segment += 1
                segment_start = rows.n
                take_time_s = 0.0
                self.operator.restart()
                obs = episode.reset(line=None, condition=condition, seed=self.seed + segment)
            if rows.n - flushed >= chunk_steps:
                self.sink.append(rows.slice(flushed, rows.n))
                flushed = rows.n
            if rows.n >= rows.capacity or not ctx.tick(obs):
                return self._abort(
                    ctx,
                    obs,
                    "stopped while recording" if rows.n < rows.capacity else "too many re-seats to fill the case",
                )
        if flushed < rows.n:
            self.sink.append(rows.slice(flushed, rows.n))
        self.result = summarize(self.case, rows.slice(0, rows.n), p)
        self.sink.finish(self.result)
        self.phase = "done"
        ctx.remember(obs)

    def _abort(self, ctx: CellContext, obs, reason: str) -> None:
        self.phase = "incomplete"
        self.sink.abort(reason)
        ctx.remember(obs)


def summarize(case: int, rows: dict[str, np.ndarray], protocol: ProbeProtocol) -> TakeResult:
    """Feature windows (per re-seated segment, none straddling a re-seat) and the label audit."""
    segment = rows["segment"]
    wrench = rows["wrench"][:, FEATURE_COLUMNS]
    motion = rows["line_offset_m"][:, [0, 2]] * 1e3
    roll = np.degrees(rows["sleeve_roll_rad"])
    bounds = []
    for s in np.unique(segment):
        index = np.flatnonzero(segment == s)
        local = sample_bounds(
            len(index), stream_rate_hz=protocol.stream_rate_hz, sample_rate_hz=protocol.sample_rate_hz
        )
        bounds.append(local + index[0])
    all_bounds = np.concatenate(bounds)[: protocol.samples_per_case] if bounds else np.zeros((0, 2), np.int64)
    features = window_means(wrench, all_bounds)
    motion_mm = window_means(motion, all_bounds)
    roll_deg = window_means(roll, all_bounds)
    audit = protocol.audit(case, motion_mm, roll_deg)
    return TakeResult(
        case=case,
        features=features,
        time_s=rows["time_s"][all_bounds[:, 1] - 1] if len(all_bounds) else np.zeros(0),
        motion_mm=motion_mm,
        roll_deg=roll_deg,
        flagged=audit.flagged,
        reasons=audit.reasons,
        n_steps=len(segment),
        segments=int(segment.max()) + 1 if len(segment) else 0,
    )

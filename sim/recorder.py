"""The probe recorder: one loop that records a probe case in takes, for any operator (script or human).

An :class:`Operator` is asked for a :class:`sim.episode.Command` at every 1 kHz step (the scripted
operator of :mod:`sim.scripted_operator`, or the studio's keyboard input). :func:`record_loop` re-seats
the line at the sleeve entrance for every take (:meth:`sim.protocol.ProbeProtocol.take_should_end`),
cuts each take after its first ``protocol.settle_s`` into the feature windows of :mod:`sim.contact_state`
(a window never straddles a re-seat), keeps exactly ``protocol.samples_per_case`` windows, audits the labels
(:func:`sim.label_audit.audit_labels`) and optionally keeps the 1 kHz trace. A take that diverges (or
senses a non-finite wrench) gives no samples. Optional hooks serve the studio: ``on_chunk`` receives the
rows while they are recorded, ``tick`` is called after every step (publish a frame, pace to the wall
clock) and stops the recording by returning False.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from sim.contact_state import steps_for_windows
from sim.episode import Command, Episode, Observation
from sim.errors import SimError
from sim.label_audit import audit_labels, window_take
from sim.line_type import LineType
from sim.protocol import ProbeCase, ProbeProtocol

#: A case whose takes keep ending before a single window closes is a broken cell, not a slow one.
MAX_TAKES_PER_CASE = 200
#: 1 kHz arrays kept in :attr:`ProbeRecording.trace` (the non-diverged takes, back to back).
TRACE_FIELDS = ("time_s", "wrench", "line_offset_m", "sleeve_roll_rad", "tip_pos_m", "insertion_depth_m", "take")


class Operator(Protocol):
    """Who pushes the line during a probe take (the script, or a human at the studio)."""

    def begin_take(self, case: ProbeCase) -> None:
        """A take of ``case`` starts: the tip is at the sleeve entrance and the push starts from zero."""

    def command(self, take_time_s: float, observation: Observation) -> Command:
        """The command for the next 1 kHz step, ``take_time_s`` into the take, given the last observation."""
        ...


class RecordingIncomplete(SimError):
    """The case did not get its samples: ``tick`` asked to stop, or too many takes gave too few windows."""


@dataclass(frozen=True, kw_only=True)
class ProbeRecording:
    """The samples of one recorded probe case.

    Attributes:
        label: the class 1..18 the case records (the label of every sample).
        X: (m, 5) feature samples Fx, Fy, Fz [N], Mx, Mz [N·m], m = ``protocol.samples_per_case``.
        time_s: (m,) end time of each sample's window on the case clock (takes back to back), s.
        take: (m,) index of the take each sample comes from.
        motion_mm: (m, 2) window mean of the commanded line offset x, z, mm.
        roll_deg: (m,) window mean of the commanded sleeve roll, degrees.
        flagged: (m,) label audit flags; ``reasons[i]`` says why ("" when not flagged).
        take_ends: per take, what ended it ("depth", "timeout", "complete" or an episode event).
        n_steps: 1 kHz steps recorded, all takes included.
        trace: :data:`TRACE_FIELDS` arrays of the non-diverged takes when recorded with ``keep_trace=True``,
            else empty.
    """

    label: int
    X: np.ndarray
    time_s: np.ndarray
    take: np.ndarray
    motion_mm: np.ndarray
    roll_deg: np.ndarray
    flagged: np.ndarray
    reasons: tuple[str, ...]
    take_ends: tuple[str, ...]
    n_steps: int
    trace: dict[str, np.ndarray] = field(default_factory=dict)


class _TakeRows:
    """The 1 kHz rows of one take, appended step by step."""

    def __init__(self) -> None:
        self.wrench: list[np.ndarray] = []
        self.offset: list[tuple[float, float, float]] = []
        self.roll: list[float] = []
        self.tip: list[np.ndarray] = []
        self.depth: list[float] = []

    def __len__(self) -> int:
        return len(self.wrench)

    def add(self, command: Command, observation: Observation) -> None:
        self.wrench.append(observation.wrench)
        self.offset.append(command.line_offset_m)
        self.roll.append(command.sleeve_roll_rad)
        self.tip.append(observation.tip_pos_m)
        self.depth.append(observation.insertion_depth_m)

    def arrays(self, start: int, stop: int, *, clock_steps: int, dt: float) -> dict[str, np.ndarray]:
        """Rows ``[start, stop)``; ``time_s`` is each step's end on the case clock, s."""
        return {
            "time_s": (clock_steps + np.arange(start + 1, stop + 1)) * dt,
            "wrench": np.asarray(self.wrench[start:stop], dtype=float).reshape(-1, 6),
            "line_offset_m": np.asarray(self.offset[start:stop], dtype=float).reshape(-1, 3),
            "sleeve_roll_rad": np.asarray(self.roll[start:stop], dtype=float),
            "tip_pos_m": np.asarray(self.tip[start:stop], dtype=float).reshape(-1, 3),
            "insertion_depth_m": np.asarray(self.depth[start:stop], dtype=float),
        }


class _ChunkEmitter:
    """Sends the rows of one take to ``on_chunk`` as they accumulate."""

    def __init__(
        self, on_chunk: Callable[[dict[str, np.ndarray]], None], *, take: int, clock_steps: int, dt: float
    ) -> None:
        self.on_chunk, self.take, self.clock_steps, self.dt = on_chunk, take, clock_steps, dt
        self.sent = 0

    def send(self, rows: _TakeRows) -> None:
        if len(rows) > self.sent:
            chunk = rows.arrays(self.sent, len(rows), clock_steps=self.clock_steps, dt=self.dt)
            chunk["take"] = np.full(len(rows) - self.sent, self.take, dtype=np.int64)
            self.on_chunk(chunk)
            self.sent = len(rows)


def _record_take(
    episode: Episode,
    observation: Observation,
    operator: Operator,
    *,
    protocol: ProbeProtocol,
    steps_needed: int,
    stop_message: str,
    emit: _ChunkEmitter | None,
    chunk_steps: int,
    tick: Callable[[Observation], bool] | None,
) -> tuple[_TakeRows, str]:
    """Step one take until it ends or has ``steps_needed`` steps; returns its rows and what ended it."""
    dt = 1.0 / protocol.stream_rate_hz
    rows = _TakeRows()
    t = 0.0
    while True:
        command = operator.command(t, observation)
        observation = episode.step(command)
        t += dt
        rows.add(command, observation)
        if emit is not None and len(rows) - emit.sent >= chunk_steps:
            emit.send(rows)
        if tick is not None and not tick(observation):
            raise RecordingIncomplete(stop_message)
        if protocol.take_should_end(
            take_time_s=t,
            insertion_depth_m=observation.insertion_depth_m,
            sleeve_length_m=observation.sleeve_length_m,
            event=observation.event,
        ):
            end = observation.event or ("timeout" if t >= protocol.max_take_s else "depth")
            break
        if len(rows) >= steps_needed:
            end = "complete"
            break
    if emit is not None:
        emit.send(rows)
    return rows, end


def record_loop(
    episode: Episode,
    line: LineType,
    case: ProbeCase,
    operator: Operator,
    *,
    protocol: ProbeProtocol,
    take_seed: Callable[[int], int],
    keep_trace: bool = False,
    on_chunk: Callable[[dict[str, np.ndarray]], None] | None = None,
    chunk_steps: int = 1000,
    tick: Callable[[Observation], bool] | None = None,
) -> ProbeRecording:
    """Record ``case`` on ``episode`` (reset to ``line`` for every take) with ``operator`` pushing.

    Args:
        take_seed: episode seed of take ``k`` (0, 1, ...).
        keep_trace: keep the 1 kHz :data:`TRACE_FIELDS` of the takes that give samples.
        on_chunk: receives rows while recording, at most ``chunk_steps`` at a time and at the end of every
            take: the ``time_s``, ``wrench``, ``line_offset_m``, ``sleeve_roll_rad``, ``tip_pos_m``,
            ``insertion_depth_m`` arrays of :class:`_TakeRows` plus ``take`` (int64), every step included.
        tick: called after every step; returning False stops the recording.

    Raises:
        RecordingIncomplete: ``tick`` returned False, or :data:`MAX_TAKES_PER_CASE` takes did not give the
            case its samples.
    """
    condition = protocol.take_condition(case.number)
    rates = {"stream_rate_hz": protocol.stream_rate_hz, "sample_rate_hz": protocol.sample_rate_hz}
    wanted = protocol.samples_per_case
    dt = 1.0 / protocol.stream_rate_hz
    parts: dict[str, list[np.ndarray]] = {"X": [], "time_s": [], "take": [], "motion_mm": [], "roll_deg": []}
    trace_parts: dict[str, list[np.ndarray]] = {name: [] for name in TRACE_FIELDS}
    take_ends: list[str] = []
    have = 0
    clock_steps = 0

    for take in range(MAX_TAKES_PER_CASE):
        if have >= wanted:
            break
        obs = episode.reset(line, condition, seed=take_seed(take))
        operator.begin_take(case)
        rows, end = _record_take(
            episode,
            obs,
            operator,
            protocol=protocol,
            # this take would complete the case
            steps_needed=protocol.settle_steps + steps_for_windows(wanted - have, **rates),
            stop_message=f"stopped while recording take {take} of case {case.number}",
            emit=None if on_chunk is None else _ChunkEmitter(on_chunk, take=take, clock_steps=clock_steps, dt=dt),
            chunk_steps=chunk_steps,
            tick=tick,
        )
        take_ends.append(end)
        wrench = np.asarray(rows.wrench, dtype=float)
        if end == "diverged" or not np.all(np.isfinite(wrench)):
            clock_steps += len(rows)  # a diverged take gives no samples: its wrench is not a contact state
            continue
        windows = window_take(
            protocol, wrench, np.asarray(rows.offset, dtype=float), np.asarray(rows.roll), max_windows=wanted - have
        )
        if len(windows.bounds):
            parts["X"].append(windows.X)
            parts["time_s"].append((clock_steps + windows.bounds[:, 1]) * dt)
            parts["take"].append(np.full(len(windows.bounds), take, dtype=np.int64))
            parts["motion_mm"].append(windows.motion_mm)
            parts["roll_deg"].append(windows.roll_deg)
            have += len(windows.bounds)
        if keep_trace:
            columns = rows.arrays(0, len(rows), clock_steps=clock_steps, dt=dt)
            columns["take"] = np.full(len(rows), take, dtype=np.int64)
            for name in TRACE_FIELDS:
                trace_parts[name].append(columns[name])
        clock_steps += len(rows)
    if have < wanted:
        raise RecordingIncomplete(
            f"case {case.number}: only {have} of {wanted} samples after {MAX_TAKES_PER_CASE} takes "
            f"(takes ended by {sorted(set(take_ends))})"
        )
    arrays = {name: np.concatenate(values) for name, values in parts.items()}
    audit = audit_labels(protocol, case.number, arrays["motion_mm"], arrays["roll_deg"])
    return ProbeRecording(
        label=case.number,
        X=arrays["X"],
        time_s=arrays["time_s"],
        take=arrays["take"],
        motion_mm=arrays["motion_mm"],
        roll_deg=arrays["roll_deg"],
        flagged=audit.flagged,
        reasons=audit.reasons,
        take_ends=tuple(take_ends),
        n_steps=clock_steps,
        trace={name: np.concatenate(values) for name, values in trace_parts.items() if values},
    )

"""Record the 18-case human probe with the scripted operator and turn it into a labelled dataset.

One case = takes of the line advancing against the sleeve while the operator pushes (``sim.protocol``
explains the re-seating); each take's 1 kHz wrench is cut into 15 Hz feature windows with
``learning.features.window_features`` and the commanded motion into the same windows for the label audit.
The case keeps exactly ``protocol.samples_per_case`` complete windows.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from learning.dataset import Dataset
from learning.features import window_features
from learning.model_file import code_version
from server.workflows.parallel import run_tasks
from sim.episode import Episode, Observation
from sim.errors import SimError
from sim.line_type import LineType
from sim.protocol import N_CASES, ProbeProtocol, ScriptedOperator, case_signs, sample_bounds, window_means

#: A case whose takes keep ending before a single window closes is a broken cell, not a slow one.
MAX_TAKES_PER_CASE = 200


@dataclass(frozen=True)
class CaseRecording:
    """One recorded probe case.

    Attributes:
        case: case number 1..18 (= the label of its samples).
        line: line-type name.
        seed: seed of the case (operator and episodes derive from it).
        X: (m, 5) feature samples Fx, Fy, Fz [N], Mx, Mz [N·m].
        time_s: (m,) end time of each sample's window on the case clock (takes back to back), s.
        take: (m,) index of the take each sample comes from.
        motion_mm: (m, 2) window mean of the commanded line offset x, z, mm.
        roll_deg: (m,) window mean of the commanded sleeve roll, degrees.
        flagged: (m,) label audit flags; ``reasons[i]`` says why ("" when not flagged).
        take_ends: per take, what ended it ("depth", "timeout" or an episode event).
        trace: 1 kHz arrays of the whole case (``time_s``, ``wrench``, commanded ``line_offset_m`` and
            ``sleeve_roll_rad``, measured ``tip_pos_m``, ``insertion_depth_m``, and ``take`` — the take index
            of each step, so exports can cut episodes at re-seats) when recorded with ``keep_trace=True``,
            else empty.
    """

    case: int
    line: str
    seed: int
    X: np.ndarray
    time_s: np.ndarray
    take: np.ndarray
    motion_mm: np.ndarray
    roll_deg: np.ndarray
    flagged: np.ndarray
    reasons: tuple[str, ...]
    take_ends: tuple[str, ...]
    trace: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def recording_id(self) -> str:
        return f"probe-{self.line}-s{self.seed}-c{self.case:02d}"


@dataclass(frozen=True)
class ProbeResult:
    """A whole probe: the dataset (all 18 cases), the per-case recordings and the audit summary."""

    dataset: Dataset
    recordings: tuple[CaseRecording, ...]
    audit: dict[str, Any]


def _seed_for(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


def _steps_for(n_windows: int, protocol: ProbeProtocol) -> int:
    """Stream steps that close ``n_windows`` feature windows (``floor(n · stream / sample)``)."""
    return int(np.floor(n_windows * protocol.stream_rate_hz / protocol.sample_rate_hz + 1e-9))


def record_case(
    line: LineType,
    case: int,
    *,
    seed: int,
    protocol: ProbeProtocol | None = None,
    on_step: Callable[[Observation], None] | None = None,
    keep_trace: bool = False,
    episode: Episode | None = None,
) -> CaseRecording:
    """Record case ``case`` with a :class:`ScriptedOperator` seeded from ``(seed, case)``.

    ``on_step(observation)`` is called after every 1 kHz step (a viewer can draw from it); ``episode``
    reuses an existing episode (its model is rebuilt only if the line differs).
    """
    protocol = protocol or ProbeProtocol()
    operator = ScriptedOperator(protocol, rng=np.random.default_rng(_seed_for(seed, case)))
    condition = protocol.take_condition(case)
    wanted = protocol.samples_per_case
    dt = 1.0 / protocol.stream_rate_hz
    parts: dict[str, list[np.ndarray]] = {"X": [], "time_s": [], "take": [], "motion_mm": [], "roll_deg": []}
    trace_parts: dict[str, list[np.ndarray]] = {}
    take_ends: list[str] = []
    have = 0
    clock_steps = 0
    for take in range(MAX_TAKES_PER_CASE):
        if have >= wanted:
            break
        take_seed = _seed_for(seed, case, take)
        if episode is None:
            episode = Episode(line, condition, seed=take_seed)
        obs = episode.reset(line, condition, seed=take_seed)
        operator.begin_take(case)
        steps_needed = _steps_for(wanted - have, protocol)  # this take would complete the case
        wrench, offset, roll = [], [], []
        tip, depth, times = [], [], []
        t = 0.0
        while True:
            command = operator.command(t)
            obs = episode.step(command)
            t += dt
            wrench.append(obs.wrench)
            offset.append(command.line_offset_m)
            roll.append(command.sleeve_roll_rad)
            if keep_trace:
                tip.append(obs.tip_pos_m)
                depth.append(obs.insertion_depth_m)
                times.append((clock_steps + len(wrench)) * dt)
            if on_step is not None:
                on_step(obs)
            if protocol.take_should_end(
                take_time_s=t,
                insertion_depth_m=obs.insertion_depth_m,
                sleeve_length_m=obs.sleeve_length_m,
                event=obs.event,
            ):
                end = obs.event or ("timeout" if t >= protocol.max_take_s else "depth")
                break
            if len(wrench) >= steps_needed:
                end = "complete"
                break
        take_ends.append(end)
        w = np.asarray(wrench, dtype=float)
        if end == "diverged" or not np.all(np.isfinite(w)):
            clock_steps += len(w)  # a diverged take gives no samples: its wrench is not a contact state
            continue
        bounds = sample_bounds(len(w), stream_rate_hz=protocol.stream_rate_hz, sample_rate_hz=protocol.sample_rate_hz)
        keep = min(len(bounds), wanted - have)
        bounds = bounds[:keep]
        if keep:
            parts["X"].append(
                window_features(w, stream_rate_hz=protocol.stream_rate_hz, sample_rate_hz=protocol.sample_rate_hz)[
                    :keep
                ]
            )
            parts["time_s"].append((clock_steps + bounds[:, 1]) * dt)
            parts["take"].append(np.full(keep, take, dtype=np.int64))
            off = np.asarray(offset, dtype=float)
            parts["motion_mm"].append(window_means(off[:, [0, 2]] * 1000.0, bounds))
            parts["roll_deg"].append(np.degrees(window_means(np.asarray(roll, dtype=float), bounds)))
            have += keep
        if keep_trace:
            for name, values in (
                ("time_s", times),
                ("wrench", wrench),
                ("line_offset_m", offset),
                ("tip_pos_m", tip),
                ("insertion_depth_m", depth),
                ("sleeve_roll_rad", roll),
                ("take", np.full(len(wrench), take)),
            ):
                trace_parts.setdefault(name, []).append(np.asarray(values, dtype=float))
        clock_steps += len(w)
    if have < wanted:
        raise SimError(
            f"case {case}: only {have} of {wanted} samples after {MAX_TAKES_PER_CASE} takes "
            f"(takes ended by {sorted(set(take_ends))})"
        )
    arrays = {k: np.concatenate(v) for k, v in parts.items()}
    audit = protocol.audit(case, arrays["motion_mm"], arrays["roll_deg"])
    return CaseRecording(
        case=int(case),
        line=line.name,
        seed=int(seed),
        X=arrays["X"],
        time_s=arrays["time_s"],
        take=arrays["take"],
        motion_mm=arrays["motion_mm"],
        roll_deg=arrays["roll_deg"],
        flagged=audit.flagged,
        reasons=audit.reasons,
        take_ends=tuple(take_ends),
        trace={k: np.concatenate(v) for k, v in trace_parts.items()},
    )


def _record_case_task(line: dict, case: int, seed: int, protocol: dict, keep_trace: bool) -> CaseRecording:
    return record_case(
        LineType.from_dict(line), case, seed=seed, protocol=ProbeProtocol.from_dict(protocol), keep_trace=keep_trace
    )


def audit_summary(recordings: tuple[CaseRecording, ...]) -> dict[str, Any]:
    """Counts of flagged samples per case and a few example reasons."""
    per_case = {str(r.case): int(r.flagged.sum()) for r in recordings}
    examples = [
        f"case {r.case} t={r.time_s[i]:.2f}s: {r.reasons[i]}" for r in recordings for i in np.flatnonzero(r.flagged)[:1]
    ]
    total = int(sum(per_case.values()))
    n = int(sum(len(r.X) for r in recordings))
    return {
        "n_samples": n,
        "n_flagged": total,
        "flagged_fraction": total / n if n else 0.0,
        "flagged_per_case": per_case,
        "examples": examples[:6],
        "takes_per_case": {str(r.case): len(r.take_ends) for r in recordings},
        "take_ends": {
            end: sum(r.take_ends.count(end) for r in recordings)
            for end in sorted({e for r in recordings for e in r.take_ends})
        },
    }


def recordings_to_dataset(
    line: LineType, recordings: tuple[CaseRecording, ...], *, seed: int, protocol: ProbeProtocol
) -> Dataset:
    """The labelled dataset of a set of case recordings (label = case number)."""
    X = np.concatenate([r.X for r in recordings])
    meta = {
        "name": f"probe-{line.name}-s{seed}",
        "kind": "probe",
        "seed": int(seed),
        "line": line.to_dict(),
        "protocol": protocol.to_dict(),
        "code_version": code_version(),
        "audit": audit_summary(recordings),
    }
    return Dataset.from_arrays(
        X,
        np.concatenate([np.full(len(r.X), r.case, dtype=np.int64) for r in recordings]),
        line=line.name,
        case=np.concatenate([np.full(len(r.X), r.case, dtype=np.int64) for r in recordings]),
        recording=np.concatenate([np.full(len(r.X), r.recording_id) for r in recordings]),
        time_s=np.concatenate([r.time_s for r in recordings]),
        source="measured",
        flagged=np.concatenate([r.flagged for r in recordings]),
        meta=meta,
    )


def _record_in_process(
    line: LineType,
    numbers: tuple[int, ...],
    *,
    seed: int,
    protocol: ProbeProtocol,
    trace_cases: tuple[int, ...],
    progress: bool,
) -> tuple[CaseRecording, ...]:
    """Record cases in this process, one episode per sleeve roll (a new roll rebuilds the cell)."""
    episodes: dict[int, Episode] = {}
    recordings = {}
    bar = tqdm(total=len(numbers), desc=f"probe {line.name}", file=sys.stderr, disable=not progress, leave=False)
    for case in sorted(numbers, key=lambda c: (protocol.take_condition(c).sleeve_roll_deg, c)):
        roll_key = case_signs(case)[2]
        if roll_key not in episodes:
            episodes[roll_key] = Episode(line, protocol.take_condition(case), seed=seed)
        recordings[case] = record_case(
            line, case, seed=seed, protocol=protocol, keep_trace=case in trace_cases, episode=episodes[roll_key]
        )
        bar.update(1)
    bar.close()
    return tuple(recordings[c] for c in numbers)


def record_probe(
    line: LineType,
    *,
    seed: int,
    protocol: ProbeProtocol | None = None,
    progress: bool = False,
    workers: int = 1,
    cases: tuple[int, ...] | None = None,
    trace_cases: tuple[int, ...] = (),
) -> ProbeResult:
    """Record all 18 cases (or ``cases``) of ``line``; ``workers`` > 1 spreads cases over processes.

    ``trace_cases`` keep their 1 kHz trace (for a Fig. 8 plot).
    """
    return record_probes(
        [(line, seed, trace_cases)], protocol=protocol, progress=progress, workers=workers, cases=cases
    )[0]


def record_probes(
    probes: list[tuple[LineType, int, tuple[int, ...]]],
    *,
    protocol: ProbeProtocol | None = None,
    progress: bool = False,
    workers: int = 1,
    cases: tuple[int, ...] | None = None,
) -> list[ProbeResult]:
    """Several probes ``(line, seed, trace_cases)`` in one process pool (no worker idles between them)."""
    protocol = protocol or ProbeProtocol()
    numbers = tuple(range(1, N_CASES + 1)) if cases is None else tuple(int(c) for c in cases)
    if workers > 1:
        tasks = [
            {
                "line": line.to_dict(),
                "case": c,
                "seed": int(seed),
                "protocol": protocol.to_dict(),
                "keep_trace": c in traced,
            }
            for line, seed, traced in probes
            for c in numbers
        ]
        names = "+".join(line.name for line, _, _ in probes)
        flat = run_tasks(_record_case_task, tasks, workers=workers, progress=progress, desc=f"probe {names}")
        groups = [tuple(flat[i * len(numbers) : (i + 1) * len(numbers)]) for i in range(len(probes))]
    else:
        groups = [
            _record_in_process(line, numbers, seed=seed, protocol=protocol, trace_cases=traced, progress=progress)
            for line, seed, traced in probes
        ]
    results = []
    for (line, seed, _), recordings in zip(probes, groups):
        dataset = recordings_to_dataset(line, recordings, seed=seed, protocol=protocol)
        results.append(ProbeResult(dataset=dataset, recordings=recordings, audit=dataset.meta["audit"]))
    return results

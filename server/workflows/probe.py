"""Record the 18-case human probe with the scripted operator and turn it into a labelled dataset.

Each case is recorded by :func:`sim.recorder.record_loop` (takes re-seated at the entrance, feature
windows per take, label audit) with a :class:`sim.scripted_operator.ScriptedOperator` seeded from
``(seed, case)``; take ``k`` of the case runs on an episode seeded from ``(seed, case, k)``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from learning.dataset import Dataset
from learning.model_file import code_version
from server.workflows.parallel import ResultStore, run_tasks
from server.workflows.task_log import task_key
from sim.contact_state import CLASSES
from sim.episode import Episode
from sim.line_type import LineType
from sim.protocol import ProbeProtocol
from sim.recorder import ProbeRecording, record_loop
from sim.scripted_operator import ScriptedOperator


@dataclass(frozen=True, kw_only=True)
class CaseRecording(ProbeRecording):
    """One scripted probe case: the recorder's samples, and the line and seed that made them."""

    line: str
    seed: int

    @property
    def case(self) -> int:
        """The probe case number (= :attr:`label`, the class its samples record)."""
        return self.label

    @property
    def recording_id(self) -> str:
        return f"probe-{self.line}-s{self.seed}-c{self.label:02d}"


@dataclass(frozen=True)
class ProbeResult:
    """A whole probe: the dataset (all 18 cases), the per-case recordings and the audit summary."""

    dataset: Dataset
    recordings: tuple[CaseRecording, ...]
    audit: dict[str, Any]


def _seed_for(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


def record_case(
    line: LineType,
    case: int,
    *,
    seed: int,
    protocol: ProbeProtocol | None = None,
    keep_trace: bool = False,
    episode: Episode | None = None,
) -> CaseRecording:
    """Record ``case`` (1..18) of ``line`` with the scripted operator (module docstring).

    ``episode`` reuses an existing episode (its model is rebuilt only if the line differs).
    """
    protocol = protocol or ProbeProtocol()
    spec = protocol.case(case)
    operator = ScriptedOperator(protocol, rng=np.random.default_rng(_seed_for(seed, case)))
    if episode is None:
        episode = Episode(line, protocol.take_condition(case), seed=_seed_for(seed, case, 0))
    recorded = record_loop(
        episode,
        line,
        spec,
        operator,
        protocol=protocol,
        take_seed=lambda take: _seed_for(seed, case, take),
        keep_trace=keep_trace,
    )
    return CaseRecording(**vars(recorded), line=line.name, seed=int(seed))


def _record_case_task(
    line: dict[str, Any], case: int, seed: int, protocol: dict[str, Any], keep_trace: bool
) -> CaseRecording:
    return record_case(
        LineType.from_dict(line), case, seed=seed, protocol=ProbeProtocol.from_dict(protocol), keep_trace=keep_trace
    )


def audit_summary(recordings: tuple[CaseRecording, ...]) -> dict[str, Any]:
    """Counts of flagged samples per case and a few example reasons."""
    per_case = {str(r.label): int(r.flagged.sum()) for r in recordings}
    examples = [
        f"case {r.label} t={r.time_s[i]:.2f}s: {r.reasons[i]}"
        for r in recordings
        for i in np.flatnonzero(r.flagged)[:1]
    ]
    total = int(sum(per_case.values()))
    n = int(sum(len(r.X) for r in recordings))
    return {
        "n_samples": n,
        "n_flagged": total,
        "flagged_fraction": total / n if n else 0.0,
        "flagged_per_case": per_case,
        "examples": examples[:6],
        "takes_per_case": {str(r.label): len(r.take_ends) for r in recordings},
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
    # from_arrays takes per-row arrays (it np.asarray's each column); its annotation names only sequences.
    return Dataset.from_arrays(
        X,
        np.concatenate([np.full(len(r.X), r.label, dtype=np.int64) for r in recordings]),
        line=line.name,
        case=np.concatenate([np.full(len(r.X), r.label, dtype=np.int64) for r in recordings]),  # type: ignore[arg-type]
        recording=np.concatenate([np.full(len(r.X), r.recording_id) for r in recordings]),  # type: ignore[arg-type]
        time_s=np.concatenate([r.time_s for r in recordings]),  # type: ignore[arg-type]
        take=np.concatenate([r.take for r in recordings]),  # type: ignore[arg-type]
        source="measured",
        flagged=np.concatenate([r.flagged for r in recordings]),  # type: ignore[arg-type]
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
        roll_key = protocol.case(case).dphi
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
    store: ResultStore | None = None,
) -> list[ProbeResult]:
    """Several probes ``(line, seed, trace_cases)`` in one process pool (no worker idles between them).

    With a ``store`` (a :class:`~server.workflows.case_store.CaseStore`) each case is kept as soon as it is
    recorded and a case already there is not recorded again; its key is every argument of the case and the
    code version.
    """
    protocol = protocol or ProbeProtocol()
    numbers = CLASSES if cases is None else tuple(int(c) for c in cases)
    if workers > 1 or store is not None:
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
        keys = [task_key(_record_case_task, dict(task, code_version=code_version())) for task in tasks]
        flat = run_tasks(
            _record_case_task, tasks, workers=workers, progress=progress, desc=f"probe {names}", store=store, keys=keys
        )
        groups = [tuple(flat[i * len(numbers) : (i + 1) * len(numbers)]) for i in range(len(probes))]
    else:
        groups = [
            _record_in_process(line, numbers, seed=seed, protocol=protocol, trace_cases=traced, progress=progress)
            for line, seed, traced in probes
        ]
    results = []
    for (line, seed, _), recordings in zip(probes, groups, strict=True):
        dataset = recordings_to_dataset(line, recordings, seed=seed, protocol=protocol)
        results.append(ProbeResult(dataset=dataset, recordings=recordings, audit=dataset.meta["audit"]))
    return results

"""A short scripted probe with its 1 kHz traces, recorded once per test session, for the export tests."""

from __future__ import annotations

from functools import lru_cache

from server.workflows.probe import ProbeResult, record_probe
from sim.catalog import get_line
from sim.protocol import ProbeProtocol

#: Two cases of 4 s each: several re-seats per case, a few seconds to record.
CASES = (7, 14)
PROTOCOL = ProbeProtocol(duration_s=4.0)


@lru_cache(maxsize=1)
def short_probe() -> ProbeResult:
    """Cases :data:`CASES` of line A, seed 3, every case with its trace."""
    return record_probe(get_line("A"), seed=3, protocol=PROTOCOL, cases=CASES, trace_cases=CASES)


def traces_of(result: ProbeResult) -> dict:
    return {r.recording_id: r.trace for r in result.recordings}

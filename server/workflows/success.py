"""The success table's cell: what a group of insertions of one row, line and condition adds up to."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class SuccessSummary:
    """Outcome of ``n`` insertions (results of :func:`server.workflows.insertion.insertion_task`).

    Attributes:
        n: insertions in the group.
        successes: how many ended with the event ``inserted``.
        success_rate: ``successes / n`` (0 for an empty group).
        mean_insertion_time_s: mean episode time of the successful ones, s (None without a success).
        max_force_N: largest sensed |F| over the group, N (0 for an empty group).
        events: count of each terminal event.
        outcomes: the terminal event of each insertion, in the given order.
    """

    n: int
    successes: int
    success_rate: float
    mean_insertion_time_s: float | None
    max_force_N: float
    events: dict[str, int] = field(default_factory=dict)
    outcomes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def summarize(results: Sequence[Mapping[str, Any]]) -> SuccessSummary:
    """Count, rate, mean time to insert, largest force and events of ``results`` (dicts with ``success``,
    ``event``, ``insertion_time_s``, ``max_force_N``)."""
    ok = [r for r in results if r["success"]]
    events: dict[str, int] = {}
    for r in results:
        events[r["event"]] = events.get(r["event"], 0) + 1
    return SuccessSummary(
        n=len(results),
        successes=len(ok),
        success_rate=len(ok) / len(results) if results else 0.0,
        mean_insertion_time_s=float(np.mean([float(r["insertion_time_s"]) for r in ok])) if ok else None,
        max_force_N=float(max(r["max_force_N"] for r in results)) if results else 0.0,
        events=events,
        outcomes=[r["event"] for r in results],
    )

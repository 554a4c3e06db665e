"""A probe take's rows streamed into storage through ``Services.recordings`` while it records.

The recording row is opened lazily with the first chunk (a take stopped during its countdown stores
nothing); every chunk is one ``append_chunk`` (its own atomic artifact); ``finish`` hands over the
windowed samples and audit so they match the studio's review exactly; ``abort`` marks the take
incomplete. Storage errors are kept in :attr:`ServicesTakeSink.error` and reported by the tab, they
never stop the physics thread mid-step.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import numpy as np

from sim.line_type import LineType
from sim.protocol import ProbeProtocol
from web.probe_take import TakeResult
from web.services_port import STREAM_FIELDS

_log = logging.getLogger(__name__)


class ServicesTakeSink:
    """:class:`web.probe_take.TakeSink` over ``services.recordings``.

    Args:
        operator: who pushed, stored with the take ("human" at the keys or sliders, "scripted").
        awaiting_review: the operator still keeps or discards the take (a hand take); a scripted fill's take is
            kept as it is stored.
        on_finish: ``(recording_id, result)`` after the take is stored complete.
        on_abort: ``(recording_id or None, reason)`` after the take is marked incomplete.
    """

    def __init__(
        self,
        services: Any,
        *,
        line: LineType,
        case: int,
        protocol: ProbeProtocol,
        seed: int,
        operator: str = "human",
        awaiting_review: bool = True,
        on_finish: Callable[[str, TakeResult], None],
        on_abort: Callable[[str | None, str], None],
    ) -> None:
        self._recordings = services.recordings
        self._line, self._case, self._protocol, self._seed = line, case, protocol, seed
        self._on_finish, self._on_abort = on_finish, on_abort
        self.operator = operator
        self._awaiting_review = awaiting_review
        self.recording_id: str | None = None
        self.error: str | None = None
        self.chunks = 0

    def append(self, chunk: dict[str, np.ndarray]) -> None:
        if self.error is not None:
            return
        try:
            if self.recording_id is None:
                row = self._recordings.start(
                    self._line.to_dict(),
                    self._case,
                    operator=self.operator,
                    seed=self._seed,
                    meta={"source": "studio", "protocol": self._protocol.to_dict()},
                    awaiting_review=self._awaiting_review,  # a hand take counts once the operator keeps it
                )
                self.recording_id = row.id
            self._recordings.append_chunk(self.recording_id, {name: chunk[name] for name in STREAM_FIELDS})
            self.chunks += 1
        except Exception as exc:  # storage failure: the take goes on, finish reports it
            self.error = f"{type(exc).__name__}: {exc}"
            _log.exception("storing a chunk of recording %s failed", self.recording_id)

    def finish(self, result: TakeResult) -> None:
        if self.error is not None or self.recording_id is None:
            self.abort(self.error or "no data was recorded")
            return
        samples = {"X": result.X, "time_s": result.time_s, "flagged": result.flagged}
        self._recordings.finish(self.recording_id, samples=samples, audit_reasons=list(result.reasons))
        self._on_finish(self.recording_id, result)

    def abort(self, reason: str) -> None:
        if self.recording_id is not None:
            try:
                self._recordings.abort(self.recording_id, reason)
            except Exception:
                _log.exception("marking recording %s incomplete failed", self.recording_id)
        self._on_abort(self.recording_id, reason)

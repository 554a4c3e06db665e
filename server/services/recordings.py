"""Recordings: takes of probe cases, recorded live in chunks (studio) or by the scripted operator (jobs).

Live takes: :meth:`RecordingService.start` opens a row in state ``recording``; each
:meth:`~RecordingService.append_chunk` stores one chunk of the 1 kHz stream as its own artifact (written
atomically) in one transaction with its chunk row; :meth:`~RecordingService.finish` joins the chunks into
one trace artifact, computes the 15 Hz feature samples and the label audit, writes the samples to the DB
and marks the take ``complete``. A take that is aborted, or left open by a crash or a closed browser
(:meth:`~RecordingService.mark_abandoned` at start-up), ends ``incomplete``; it never points at a
half-written file because every file is complete before its row commits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from learning.model_file import code_version
from server.db.base import utcnow
from server.db.models import SAMPLE_COLUMNS, Artifact, FeatureSample, Job, Recording, RecordingChunk
from server.errors import Conflict, Invalid
from server.jobs.owner import owner_is_dead
from server.services.common import Page, ServiceContext, check_int, domain_errors, fetch_or_not_found, newest_first_page
from server.services.line_types import LineTypeService, refuse_other_parameters_in
from sim.contact_state import N_CLASSES
from sim.label_audit import audit_labels, window_take
from sim.protocol import ProbeProtocol

#: A take's ``meta`` key and value while the operator has not yet kept it.
REVIEW_KEY, REVIEW_PENDING = "review", "pending"

#: Arrays of a live chunk: name -> trailing shape (the leading axis is the step).
STREAM_FIELDS: dict[str, tuple[int, ...]] = {
    "time_s": (),
    "wrench": (6,),
    "line_offset_m": (3,),
    "sleeve_roll_rad": (),
    "tip_pos_m": (3,),
}
#: Largest chunk accepted, steps (60 s at 1 kHz).
MAX_CHUNK_STEPS = 60_000
#: Longest take, steps (10 min at 1 kHz).
MAX_TAKE_STEPS = 600_000
OPERATORS = ("human", "scripted")


def check_stream(arrays: Mapping[str, Any], *, max_steps: int = MAX_CHUNK_STEPS) -> dict[str, np.ndarray]:
    """Validate a block of stream arrays (same length, right shapes, finite) and return float64 copies."""
    out: dict[str, np.ndarray] = {}
    n = None
    for name, tail in STREAM_FIELDS.items():
        if name not in arrays:
            raise Invalid("is missing", field=name, allowed=f"keys {', '.join(STREAM_FIELDS)}")
        arr = np.asarray(arrays[name], dtype=np.float64)
        n = arr.shape[0] if n is None and arr.ndim >= 1 else n
        if arr.ndim != 1 + len(tail) or arr.shape[1:] != tail or arr.shape[0] != n:
            raise Invalid(
                f"has shape {arr.shape}",
                field=name,
                allowed=f"({n if n is not None else 'n'}, {', '.join(map(str, tail))})" if tail else f"({n},)",
            )
        if not np.all(np.isfinite(arr)):
            raise Invalid("holds non-finite values", field=name, allowed="finite numbers")
        out[name] = arr
    if not n or n > max_steps:
        raise Invalid(f"{n} steps", field="time_s", allowed=f"1..{max_steps} steps")
    return out


def stream_samples(
    stream: Mapping[str, np.ndarray], case: int, protocol: ProbeProtocol | None = None
) -> dict[str, np.ndarray]:
    """15 Hz feature samples of a 1 kHz take (one take, no re-seat inside): X (m, 5), time_s (m,) at each
    window's end, flagged (m,) by the label audit of ``case``."""
    protocol = protocol or ProbeProtocol()
    with domain_errors("stream"):
        windows = window_take(protocol, stream["wrench"], stream["line_offset_m"], stream["sleeve_roll_rad"])
        audit = audit_labels(protocol, case, windows.motion_mm, windows.roll_deg)
    time_s = stream["time_s"][windows.bounds[:, 1] - 1] if len(windows.bounds) else np.zeros(0)
    return {"X": windows.X, "time_s": time_s, "flagged": np.asarray(audit.flagged, dtype=bool)}


class RecordingService:
    """Live and scripted probe recordings."""

    def __init__(self, service_context: ServiceContext, line_types: LineTypeService) -> None:
        self._context = service_context
        self._line_types = line_types

    # ---- live takes ------------------------------------------------------------------------------
    def start(
        self,
        line: str | Mapping[str, Any],
        case: int,
        *,
        operator: str = "human",
        seed: int | None = None,
        meta: Mapping[str, Any] | None = None,
        job_id: str | None = None,
        group_id: str | None = None,
        awaiting_review: bool = False,
    ) -> Recording:
        """Open a take of ``case`` (1..18) on ``line`` (a line-type name or LineType object).

        ``awaiting_review``: the operator still has to keep the take (:meth:`keep`); until then it does not
        count among the :meth:`kept` takes, whatever happens to the studio meanwhile.

        ``meta`` is stored with the take; its ``protocol`` (a :meth:`ProbeProtocol.to_dict`) defaults to the
        default protocol and ``code_version`` to this code's, so every take says how it was recorded.
        """
        line_type = self._line_types.resolve(line)
        check_int("case", case, 1, N_CLASSES)
        if operator not in OPERATORS:
            raise Invalid(f"{operator!r}", field="operator", allowed=", ".join(OPERATORS))
        with self._context.db.write() as session:
            refuse_other_parameters_in(session, [line_type], field="line.name")
            row = Recording(
                line_name=line_type.name,
                line_params=line_type.to_dict(),
                case=case,
                operator=operator,
                seed=seed,
                status="recording",
                meta={
                    "protocol": ProbeProtocol().to_dict(),
                    "code_version": code_version(),
                    **(meta or {}),
                    **({REVIEW_KEY: REVIEW_PENDING} if awaiting_review else {}),
                },
                job_id=job_id,
                group_id=group_id,
                owner=self._context.jobs.owner,
            )
            session.add(row)
            session.flush()
            return row

    def _open_row(self, session: Session, recording_id: str, *, lock: bool = True) -> Recording:
        # FOR UPDATE: on PostgreSQL two appends to one take must not both read the same n_chunks.
        row = fetch_or_not_found(session, Recording, recording_id, "recording", field="recording_id", lock=lock)
        if row.status != "recording":
            raise Conflict(f"recording {recording_id} is {row.status}", field="status", allowed="recording")
        return row

    def append_chunk(self, recording_id: str, arrays: Mapping[str, Any]) -> int:
        """Store one chunk of the take's 1 kHz stream; returns the chunk index."""
        stream = check_stream(arrays)
        with self._context.db.write() as session:
            row = self._open_row(session, recording_id)
            steps = session.scalar(
                select(func.coalesce(func.sum(RecordingChunk.n_steps), 0)).where(
                    RecordingChunk.recording_id == recording_id
                )
            )
            if int(steps or 0) + len(stream["time_s"]) > MAX_TAKE_STEPS:
                raise Invalid("the take is too long", field="time_s", allowed=f"<= {MAX_TAKE_STEPS} steps per take")
            artifact = self._context.store.put_arrays(session, "chunk", stream)
            index = row.n_chunks
            session.add(
                RecordingChunk(
                    recording_id=recording_id, index=index, n_steps=len(stream["time_s"]), artifact_id=artifact.id
                )
            )
            row.n_chunks = index + 1
            return index

    def finish(
        self,
        recording_id: str,
        *,
        samples: Mapping[str, np.ndarray] | None = None,
        audit_reasons: list[str] | None = None,
    ) -> Recording:
        """Join the chunks and mark the take complete.

        ``samples`` (X (m, 5), time_s (m,) at window ends, flagged (m,)) come from a caller that windowed
        the stream itself (studio takes re-seat the line, and windows must not straddle a re-seat);
        without them the whole stream is windowed and audited here.
        """
        with self._context.db.read() as session:
            row = self._open_row(session, recording_id, lock=False)
            chunks = session.scalars(
                select(Artifact)
                .join(RecordingChunk, RecordingChunk.artifact_id == Artifact.id)
                .where(RecordingChunk.recording_id == recording_id)
                .order_by(RecordingChunk.index)
            ).all()
            case = row.case
        if not chunks:
            raise Conflict("the take has no data", field="recording_id", allowed="a take with at least one chunk")
        parts = [self._context.store.load_arrays(chunk) for chunk in chunks]
        stream = {name: np.concatenate([p[name] for p in parts]) for name in STREAM_FIELDS}
        return self.complete(
            recording_id, stream, case=case, samples=samples, drop_chunks=chunks, audit_reasons=audit_reasons
        )

    def complete(
        self,
        recording_id: str,
        stream: Mapping[str, np.ndarray],
        *,
        case: int | None = None,
        samples: Mapping[str, np.ndarray] | None = None,
        drop_chunks: Sequence[Artifact] | None = None,
        audit_reasons: list[str] | None = None,
    ) -> Recording:
        """Write the trace and feature samples of a take and mark it complete.

        ``samples`` (X, time_s, flagged) may be given by a workflow that windowed the stream itself
        (the scripted recorder never lets a window straddle a re-seat); otherwise they are computed here.
        """
        with self._context.db.read() as session:
            case = case if case is not None else self._open_row(session, recording_id, lock=False).case
        if samples is None:
            samples = stream_samples(stream, case)
        X = np.asarray(samples["X"], dtype=np.float64)
        flagged = np.asarray(samples["flagged"], dtype=bool)
        times = np.asarray(samples["time_s"], dtype=np.float64)
        m = X.shape[0] if X.ndim == 2 else -1
        if X.shape != (m, 5) or flagged.shape != (m,) or times.shape != (m,):
            raise Invalid(
                f"X {X.shape}, time_s {times.shape}, flagged {flagged.shape}",
                field="samples",
                allowed="X (m, 5), time_s (m,), flagged (m,)",
            )
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(times))):
            raise Invalid("holds non-finite values", field="samples", allowed="finite N, N·m and s")
        trace = {name: np.asarray(value) for name, value in stream.items() if np.asarray(value).dtype.kind in "biuf"}
        with self._context.db.write() as session:
            row = self._open_row(session, recording_id)
            artifact = self._context.store.put_arrays(session, "trace", trace)
            session.add_all(
                FeatureSample(
                    recording_id=recording_id,
                    index=i,
                    time_s=float(times[i]),
                    fx_N=float(x[0]),
                    fy_N=float(x[1]),
                    fz_N=float(x[2]),
                    mx_Nm=float(x[3]),
                    mz_Nm=float(x[4]),
                    label=case,
                    flagged=bool(flagged[i]),
                )
                for i, x in enumerate(X)
            )
            row.trace_artifact_id = artifact.id
            row.n_samples = int(len(X))
            row.n_flagged = int(flagged.sum())
            steps = len(np.asarray(stream["time_s"]))
            row.duration_s = float(np.asarray(stream["time_s"])[-1] - np.asarray(stream["time_s"])[0]) if steps else 0.0
            if audit_reasons is not None:
                row.meta = dict(row.meta, audit_reasons=[r for r in audit_reasons if r][:50])
            row.status = "complete"
            row.completed_at = utcnow()
            if drop_chunks:
                session.execute(delete(RecordingChunk).where(RecordingChunk.recording_id == recording_id))
                for chunk in drop_chunks:
                    self._context.store.delete(session, session.merge(chunk))
            return row

    def abort(self, recording_id: str, reason: str = "aborted by the operator") -> Recording:
        """Mark an open take incomplete (its chunks stay for inspection; no samples are written)."""
        with self._context.db.write() as session:
            row = self._open_row(session, recording_id)
            row.status = "incomplete"
            row.status_reason = str(reason)[:500]
            row.completed_at = utcnow()
            return row

    def end_failed(self, recording_id: str, reason: str) -> bool:
        """End an open take whose recording raised: deleted when nothing was stored for it, else :meth:`abort`.

        A scripted take stores nothing until it completes (the worker returns the whole take), so a take that
        failed before any chunk would be an empty ``incomplete`` row with nothing to inspect; the failure
        itself is the job's error. Live takes with chunks stay, marked incomplete, for inspection.
        Returns True when the take was deleted.
        """
        with self._context.db.write() as session:
            row = self._open_row(session, recording_id)
            if row.chunks or row.trace_artifact_id:
                row.status = "incomplete"
                row.status_reason = str(reason)[:500]
                row.completed_at = utcnow()
                return False
            self._delete(session, recording_id)
            return True

    def discard(self, recording_id: str) -> None:
        """Delete a take, its samples and its files (datasets built from it keep their own copy)."""
        with self._context.db.write() as session:
            self._delete(session, recording_id)

    def keep(self, recording_id: str, *, replacing: str | None = None) -> Recording:
        """The operator keeps a complete take: it counts in :meth:`kept` from now on. ``replacing`` (the
        case's previous kept take) is deleted in the same transaction, so the case never has none or two.

        Raises NotFound (``recording_id`` / ``replacing``), Conflict when the take is not complete or
        ``replacing`` is another case's or line's take.
        """
        with self._context.db.write() as session:
            row = fetch_or_not_found(session, Recording, recording_id, "recording", field="recording_id", lock=True)
            if row.status != "complete":
                raise Conflict(f"recording {recording_id} is {row.status}", field="recording_id", allowed="complete")
            if replacing is not None and replacing != recording_id:
                old = fetch_or_not_found(session, Recording, replacing, "recording", field="replacing", lock=True)
                if (old.line_name, old.case) != (row.line_name, row.case):
                    raise Conflict(
                        f"recording {replacing} is case {old.case} of {old.line_name}",
                        field="replacing",
                        allowed=f"a take of case {row.case} of {row.line_name}",
                    )
                self._delete(session, replacing)
            row.meta = {key: value for key, value in (row.meta or {}).items() if key != REVIEW_KEY}
            session.flush()
            return row

    def _delete(self, session: Session, recording_id: str) -> None:
        row = fetch_or_not_found(session, Recording, recording_id, "recording", field="recording_id")
        artifact_ids = [c.artifact_id for c in row.chunks]
        if row.trace_artifact_id:
            artifact_ids.append(row.trace_artifact_id)
        session.execute(delete(FeatureSample).where(FeatureSample.recording_id == recording_id))
        session.execute(delete(RecordingChunk).where(RecordingChunk.recording_id == recording_id))
        session.delete(row)
        session.flush()
        for artifact_id in artifact_ids:
            artifact = session.get(Artifact, artifact_id)
            if artifact is not None:
                self._context.store.delete(session, artifact)

    def mark_abandoned(self, reason: str = "the server stopped during the take") -> int:
        """Mark takes still ``recording`` incomplete when nothing can finish them any more.

        A take is abandoned when its job (if any) is no longer queued or running and the process that
        recorded it is provably gone (``server.jobs.owner.owner_is_dead``); takes of live server processes
        sharing the database are left alone. Returns how many takes were closed.
        """
        with self._context.db.write() as session:
            active_jobs = select(Job.id).where(Job.state.in_(("queued", "running")))
            candidates = session.scalars(
                select(Recording)
                .where(Recording.status == "recording")
                .where((Recording.job_id.is_(None)) | (Recording.job_id.not_in(active_jobs)))
                .with_for_update()
            ).all()
            closed = 0
            for row in candidates:
                if not owner_is_dead(row.owner):
                    continue
                row.status = "incomplete"
                row.status_reason = reason
                row.completed_at = utcnow()
                closed += 1
            return closed

    # ---- reading ---------------------------------------------------------------------------------
    def list(
        self,
        *,
        limit: int = 50,
        offset: int = 0,
        line: str | None = None,
        status: str | None = None,
        case: int | None = None,
        group_id: str | None = None,
    ) -> Page[Recording]:
        where = [
            clause
            for value, clause in (
                (line, Recording.line_name == line),
                (status, Recording.status == status),
                (case, Recording.case == case),
                (group_id, Recording.group_id == group_id),
            )
            if value is not None
        ]
        return newest_first_page(self._context.db, Recording, limit=limit, offset=offset, where=where)

    def kept(self, line: str, *, protocol: Mapping[str, Any] | None = None) -> dict[int, Recording]:
        """The complete takes of line type ``line`` (a name), newest per case: case (1..18) -> row. Takes
        still awaiting the operator's review (:meth:`start` ``awaiting_review``) do not count.

        With ``protocol`` (a :meth:`sim.protocol.ProbeProtocol.to_dict`) only takes recorded under that
        protocol count; a take stored without one was recorded under the default protocol. This is what
        the studio resumes a probe from.
        """
        wanted = dict(protocol) if protocol is not None else None
        default = ProbeProtocol().to_dict()
        with self._context.db.read() as session:
            rows = session.scalars(
                select(Recording)
                .where(Recording.line_name == line, Recording.status == "complete")
                .order_by(Recording.completed_at.desc(), Recording.id.desc())
            ).all()
        kept: dict[int, Recording] = {}
        for row in rows:
            meta = row.meta or {}
            if meta.get(REVIEW_KEY) == REVIEW_PENDING:
                continue
            if wanted is not None and meta.get("protocol", default) != wanted:
                continue
            kept.setdefault(row.case, row)
        return dict(sorted(kept.items()))

    def get(self, recording_id: str) -> Recording:
        with self._context.db.read() as session:
            row = fetch_or_not_found(session, Recording, recording_id, "recording", field="recording_id")
            return row

    def samples(self, recording_id: str) -> dict[str, np.ndarray]:
        """The take's feature samples: X (m, 5) N/N·m, time_s (m,), label (m,), flagged (m,)."""
        self.get(recording_id)
        with self._context.db.read() as session:
            rows = session.execute(
                select(*SAMPLE_COLUMNS).where(FeatureSample.recording_id == recording_id).order_by(FeatureSample.index)
            ).all()
        return {
            "X": np.array([r[1:6] for r in rows], dtype=np.float64).reshape(-1, 5),
            "time_s": np.array([r[0] for r in rows], dtype=np.float64),
            "label": np.array([r[6] for r in rows], dtype=np.int64),
            "flagged": np.array([bool(r[7]) for r in rows], dtype=bool),
        }

    def trace_artifact(self, recording_id: str) -> Artifact:
        row = self.get(recording_id)
        if row.trace_artifact_id is None:
            raise Conflict(
                f"recording {recording_id} is {row.status} and has no trace",
                field="recording_id",
                allowed="complete recordings",
            )
        with self._context.db.read() as session:
            return session.get_one(Artifact, row.trace_artifact_id)

    def trace(self, recording_id: str) -> dict[str, np.ndarray]:
        """The 1 kHz trace of a complete take (for replay)."""
        return self._context.store.load_arrays(self.trace_artifact(recording_id))

"""Recordings of probe cases and their 15 Hz feature samples.

A recording is one take of one probe case (scripted or by a human operator in the studio). While it
records, the 1 kHz stream arrives in chunks, each stored as its own artifact; on completion the chunks are
joined into one trace artifact and the 15 Hz feature samples are written to ``feature_samples``. A take
that never completes (crash, closed browser) ends ``incomplete``; it never points at a half-written file.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Boolean, Float, ForeignKey, Integer, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column, relationship

from server.db.base import Base, UTCDateTime, created_at_column, id_column

#: Life cycle of a recording.
RECORDING_STATUSES = ("recording", "complete", "incomplete")


class Recording(Base):
    """One take of one probe case.

    Attributes:
        line_name / line_params: the line type (``LineType.to_dict()``) the take was recorded on.
        case: probe case 1..18.
        operator: "scripted" or "human".
        seed: seed of the scripted operator and sensor noise (None for human takes).
        status: one of :data:`RECORDING_STATUSES`; ``status_reason`` says why a take is incomplete.
        n_samples: number of 15 Hz feature samples; ``n_flagged`` of them contradict the case (label audit).
        duration_s: recorded simulation time, s.
        trace_artifact_id: the joined 1 kHz trace (npz) once complete.
        group_id: shared by the 18 takes of one whole-protocol request.
        job_id: job that produced the take (None for live studio takes).
        owner: the server process that records the take (``server.jobs.owner`` id), so a restart only
            closes takes whose process is gone.
    """

    __tablename__ = "recordings"

    id: Mapped[str] = id_column("rec")
    line_name: Mapped[str] = mapped_column(String(64), nullable=False, index=True)
    line_params: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    case: Mapped[int] = mapped_column(Integer, nullable=False)
    operator: Mapped[str] = mapped_column(String(16), nullable=False)
    seed: Mapped[int | None] = mapped_column(Integer, nullable=True)
    status: Mapped[str] = mapped_column(String(16), nullable=False, default="recording", index=True)
    status_reason: Mapped[str | None] = mapped_column(String(500), nullable=True)
    n_samples: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    n_flagged: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    n_chunks: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    duration_s: Mapped[float] = mapped_column(Float, nullable=False, default=0.0)
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False, default=dict)
    trace_artifact_id: Mapped[str | None] = mapped_column(ForeignKey("artifacts.id"), nullable=True)
    group_id: Mapped[str | None] = mapped_column(String(32), nullable=True, index=True)
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    owner: Mapped[str | None] = mapped_column(String(200), nullable=True)
    created_at: Mapped[datetime] = created_at_column()
    completed_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)

    samples: Mapped[list[FeatureSample]] = relationship(
        back_populates="recording", cascade="all, delete-orphan", passive_deletes=True, order_by="FeatureSample.index"
    )
    chunks: Mapped[list[RecordingChunk]] = relationship(
        cascade="all, delete-orphan", passive_deletes=True, order_by="RecordingChunk.index"
    )


class RecordingChunk(Base):
    """One flushed chunk of a live take's 1 kHz stream (an npz artifact)."""

    __tablename__ = "recording_chunks"
    __table_args__ = (UniqueConstraint("recording_id", "index"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    recording_id: Mapped[str] = mapped_column(ForeignKey("recordings.id", ondelete="CASCADE"), nullable=False)
    index: Mapped[int] = mapped_column(Integer, nullable=False)
    n_steps: Mapped[int] = mapped_column(Integer, nullable=False)
    artifact_id: Mapped[str] = mapped_column(ForeignKey("artifacts.id"), nullable=False)


class FeatureSample(Base):
    """One 15 Hz feature sample: the mean wrench features over one window, with its label.

    Forces in N, moments in N·m, paper frame. ``label`` is the case's class 1..18; ``flagged`` marks
    samples whose commanded motion contradicts the case.
    """

    __tablename__ = "feature_samples"
    __table_args__ = (UniqueConstraint("recording_id", "index"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    recording_id: Mapped[str] = mapped_column(ForeignKey("recordings.id", ondelete="CASCADE"), nullable=False)
    index: Mapped[int] = mapped_column(Integer, nullable=False)
    time_s: Mapped[float] = mapped_column(Float, nullable=False)
    fx_N: Mapped[float] = mapped_column(Float, nullable=False)
    fy_N: Mapped[float] = mapped_column(Float, nullable=False)
    fz_N: Mapped[float] = mapped_column(Float, nullable=False)
    mx_Nm: Mapped[float] = mapped_column(Float, nullable=False)
    mz_Nm: Mapped[float] = mapped_column(Float, nullable=False)
    label: Mapped[int] = mapped_column(Integer, nullable=False)
    flagged: Mapped[bool] = mapped_column(Boolean, nullable=False, default=False)

    recording: Mapped[Recording] = relationship(back_populates="samples")


#: What a feature sample holds (time s, the wrench window mean N / N·m, label, flagged), in this order.
SAMPLE_COLUMNS = (
    FeatureSample.time_s,
    FeatureSample.fx_N,
    FeatureSample.fy_N,
    FeatureSample.fz_N,
    FeatureSample.mx_Nm,
    FeatureSample.mz_Nm,
    FeatureSample.label,
    FeatureSample.flagged,
)

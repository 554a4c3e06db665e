"""Autonomous insertion runs: inputs (model, line, condition, seed) and the outcome."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Boolean, Float, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, UTCDateTime, created_at_column, id_column

#: Life cycle of a run.
RUN_STATUSES = ("queued", "running", "succeeded", "failed")


class Run(Base):
    """One discrete-event insertion of a line by a model from an initial condition.

    Attributes:
        condition: ``InitialCondition.to_dict()`` (mm, deg).
        status: one of :data:`RUN_STATUSES` (the run's execution, not the insertion outcome).
        success: the insertion reached the sleeve end; ``event`` is the terminal event.
        insertion_time_s, final_depth_m, max_force_N: outcome measures (s, m, N).
        timeline: events and class decisions over time (JSON).
        trace_artifact_id: the 1 kHz trace (npz) for replay.
        sweep_id / task_key: a sweep's run; ``task_key`` is unique so a sweep result is written once.
        code_version: package version that produced the run.
    """

    __tablename__ = "runs"

    id: Mapped[str] = id_column("run")
    model_id: Mapped[str] = mapped_column(ForeignKey("models.id"), nullable=False, index=True)
    line_name: Mapped[str] = mapped_column(String(64), nullable=False)
    line_params: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    condition: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    seed: Mapped[int] = mapped_column(Integer, nullable=False)
    mode: Mapped[str] = mapped_column(String(16), nullable=False, default="headless")
    status: Mapped[str] = mapped_column(String(16), nullable=False, default="queued", index=True)
    error: Mapped[str | None] = mapped_column(String(1000), nullable=True)
    success: Mapped[bool | None] = mapped_column(Boolean, nullable=True)
    event: Mapped[str | None] = mapped_column(String(32), nullable=True)
    insertion_time_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    final_depth_m: Mapped[float | None] = mapped_column(Float, nullable=True)
    max_force_N: Mapped[float | None] = mapped_column(Float, nullable=True)
    timeline: Mapped[list[Any]] = mapped_column(JSON, nullable=False, default=list)
    trace_artifact_id: Mapped[str | None] = mapped_column(ForeignKey("artifacts.id"), nullable=True)
    sweep_id: Mapped[str | None] = mapped_column(ForeignKey("sweeps.id", ondelete="CASCADE"), nullable=True, index=True)
    task_key: Mapped[str | None] = mapped_column(String(200), nullable=True, unique=True)
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    code_version: Mapped[str] = mapped_column(String(32), nullable=False)
    created_at: Mapped[datetime] = created_at_column()
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)

"""Sweeps: models × lines × conditions × seeds, fanned out as runs, summarised as a success table."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, UTCDateTime, created_at_column, id_column

#: Life cycle of a sweep.
SWEEP_STATUSES = ("queued", "running", "succeeded", "failed", "cancelled")


class Sweep(Base):
    """A grid of runs.

    Attributes:
        spec: ``{"model_ids": [...], "lines": [names], "conditions": [condition dicts], "seeds": [ints]}``.
        n_tasks: grid size; ``n_done`` runs have a stored result.
        summary: success table rows (model, line, condition → success rate, mean insertion time, max |F|).
    """

    __tablename__ = "sweeps"

    id: Mapped[str] = id_column("swp")
    name: Mapped[str] = mapped_column(String(128), nullable=False)
    spec: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    status: Mapped[str] = mapped_column(String(16), nullable=False, default="queued", index=True)
    n_tasks: Mapped[int] = mapped_column(Integer, nullable=False)
    n_done: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    summary: Mapped[list[Any]] = mapped_column(JSON, nullable=False, default=list)
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = created_at_column()
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)

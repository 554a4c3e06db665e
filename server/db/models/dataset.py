"""Datasets: immutable feature datasets stored as an npz + JSON manifest artifact pair."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, created_at_column, id_column

#: How a dataset came to be.
DATASET_ORIGINS = ("recordings", "generation", "upload", "derived")


class DatasetRow(Base):
    """A stored :class:`learning.dataset.Dataset`; rows are never updated after insertion.

    Attributes:
        origin: one of :data:`DATASET_ORIGINS`.
        line_name: the line type the samples belong to (the target line for generated data).
        n_samples / n_measured / n_virtual / n_flagged: sample counts.
        meta: the dataset's provenance dict (seed, line params, source ids, code version).
        npz_artifact_id / manifest_artifact_id: the two files written by ``Dataset.save``.
        job_id: the job that produced it, if any.
    """

    __tablename__ = "datasets"

    id: Mapped[str] = id_column("ds")
    name: Mapped[str] = mapped_column(String(128), nullable=False)
    origin: Mapped[str] = mapped_column(String(16), nullable=False)
    line_name: Mapped[str] = mapped_column(String(64), nullable=False, index=True)
    n_samples: Mapped[int] = mapped_column(Integer, nullable=False)
    n_measured: Mapped[int] = mapped_column(Integer, nullable=False)
    n_virtual: Mapped[int] = mapped_column(Integer, nullable=False)
    n_flagged: Mapped[int] = mapped_column(Integer, nullable=False)
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    npz_artifact_id: Mapped[str] = mapped_column(ForeignKey("artifacts.id"), nullable=False)
    manifest_artifact_id: Mapped[str] = mapped_column(ForeignKey("artifacts.id"), nullable=False)
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = created_at_column()

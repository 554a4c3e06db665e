"""Trained LVQ models: an npz artifact (arrays only) plus the JSON manifest kept in the row."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Float, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, created_at_column, id_column

#: How a model came to be.
MODEL_ORIGINS = ("training", "upload")


class ModelRow(Base):
    """A stored :class:`learning.lvq.LVQClassifier`.

    Attributes:
        origin: one of :data:`MODEL_ORIGINS`.
        n_prototypes: competitive neurons S1.
        accuracy: training-set accuracy in [0, 1] (None for uploads without metrics).
        metrics: accuracy, 18×18 confusion matrix (rows = true class), per-class recall.
        manifest: the model file's JSON manifest, verbatim; with the npz it reloads the model.
        dataset_ids: datasets it was trained on.
    """

    __tablename__ = "models"

    id: Mapped[str] = id_column("mdl")
    name: Mapped[str] = mapped_column(String(128), nullable=False)
    origin: Mapped[str] = mapped_column(String(16), nullable=False)
    n_prototypes: Mapped[int] = mapped_column(Integer, nullable=False)
    accuracy: Mapped[float | None] = mapped_column(Float, nullable=True)
    metrics: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    manifest: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    dataset_ids: Mapped[list[str]] = mapped_column(JSON, nullable=False)
    npz_artifact_id: Mapped[str] = mapped_column(ForeignKey("artifacts.id"), nullable=False)
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = created_at_column()

"""Trained models: stored as an npz artifact plus the JSON manifest in the row; loaded without pickle.

Uploads go through :func:`learning.model_file.load_model_bytes`, which validates every array and the
manifest and never unpickles, before anything is stored.
"""

from __future__ import annotations

import json
from typing import Any

from sqlalchemy import String, cast, false, func, or_, select
from sqlalchemy.orm import Session

from learning.model_file import load_model_bytes, save_model
from server.db.models import Artifact, DatasetRow, ModelRow, Run
from server.errors import Conflict
from server.services.common import (
    Page,
    ServiceContext,
    check_name,
    domain_errors,
    fetch_or_not_found,
    newest_first_page,
)
from server.services.deletion import delete_atomically, refuse_if_in_use
from server.services.preflight import check_prototypes


def _metrics_json(metrics: dict[str, Any] | None) -> dict[str, Any]:
    """Metrics as plain JSON (numpy arrays to lists)."""
    if not metrics:
        return {}
    plain: dict[str, Any] = json.loads(
        json.dumps(metrics, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v))
    )
    return plain


def _trained_on(dataset_id: str) -> Any:
    """``ModelRow.dataset_ids`` (a JSON list) holds ``dataset_id``: a text match on the JSON, the same on
    SQLite and PostgreSQL. Ids never hold quotes or backslashes, so such a filter matches nothing."""
    if '"' in dataset_id or "\\" in dataset_id:
        return false()
    escaped = dataset_id.replace("%", "\\%").replace("_", "\\_")
    return cast(ModelRow.dataset_ids, String).like(f'%"{escaped}"%', escape="\\")


class ModelService:
    """Store, list, read, download and load LVQ models."""

    def __init__(self, service_context: ServiceContext) -> None:
        self._context = service_context

    def store(
        self,
        model: Any,
        *,
        name: str,
        origin: str,
        metrics: dict[str, Any] | None = None,
        provenance: dict[str, Any] | None = None,
        dataset_ids: list[str] | None = None,
        job_id: str | None = None,
        session: Session | None = None,
    ) -> ModelRow:
        """Save a fitted :class:`learning.lvq.LVQClassifier` and insert its row."""
        metrics = _metrics_json(metrics)
        with self._context.store.scratch_dir() as scratch:
            with domain_errors("model"):
                save_model(model, scratch / "model", metrics=metrics, provenance=provenance or {})
            npz_bytes = (scratch / "model.npz").read_bytes()
            manifest_text = (scratch / "model.json").read_text(encoding="utf-8")
        return self._insert(
            npz_bytes,
            manifest_text,
            name=name,
            origin=origin,
            metrics=metrics,
            n_prototypes=int(len(model.prototypes_)),
            dataset_ids=dataset_ids or [],
            job_id=job_id,
            session=session,
        )

    def upload(self, npz_bytes: bytes, manifest_json: str, *, name: str | None = None) -> ModelRow:
        """Validate an uploaded model pair (never unpickled) and store it."""
        with domain_errors("upload"):
            model, manifest = load_model_bytes(npz_bytes, manifest_json)
        check_prototypes(model)  # finite is not enough: 1e308 overflows every distance at the first run
        metrics = manifest.get("metrics") if isinstance(manifest.get("metrics"), dict) else {}
        return self._insert(
            npz_bytes,
            manifest_json,
            name=name or "uploaded model",
            origin="upload",
            metrics=_metrics_json(metrics),
            n_prototypes=int(len(model.prototypes_)),
            dataset_ids=[],
            job_id=None,
            session=None,
        )

    def _insert(
        self,
        npz_bytes: bytes,
        manifest_text: str,
        *,
        name: str,
        origin: str,
        metrics: dict[str, Any],
        n_prototypes: int,
        dataset_ids: list[str],
        job_id: str | None,
        session: Session | None,
    ) -> ModelRow:
        name = check_name(name)
        manifest = json.loads(manifest_text)
        accuracy = metrics.get("accuracy")

        with self._context.db.joined(session) as s:
            artifact = self._context.store.put_bytes(s, "model", ".npz", npz_bytes)
            row = ModelRow(
                name=name,
                origin=origin,
                n_prototypes=n_prototypes,
                accuracy=float(accuracy) if isinstance(accuracy, (int, float)) else None,
                metrics=metrics,
                manifest=manifest,
                dataset_ids=list(dataset_ids),
                npz_artifact_id=artifact.id,
                job_id=job_id,
            )
            s.add(row)
            s.flush()
            return row

    def list(
        self, *, limit: int = 50, offset: int = 0, line: str | None = None, dataset: str | None = None
    ) -> Page[ModelRow]:
        """Models, newest first; ``dataset``: trained on that dataset; ``line``: on a dataset of that line."""
        where: list[Any] = []
        if dataset is not None:
            where.append(_trained_on(dataset))
        if line is not None:
            with self._context.db.read() as session:
                ids = session.scalars(select(DatasetRow.id).where(DatasetRow.line_name == line)).all()
            where.append(or_(*(_trained_on(i) for i in ids)) if ids else false())
        return newest_first_page(self._context.db, ModelRow, limit=limit, offset=offset, where=where)

    def get(self, model_id: str) -> ModelRow:
        with self._context.db.read() as session:
            return fetch_or_not_found(session, ModelRow, model_id, "model", field="model_id")

    def files(self, model_id: str) -> tuple[bytes, str]:
        """``(npz bytes, manifest JSON)`` of a stored model, checksum verified (download, sweeps)."""
        row = self.get(model_id)
        with self._context.db.read() as session:
            artifact = session.get_one(Artifact, row.npz_artifact_id)
        return self._context.store.read_bytes(artifact), json.dumps(row.manifest)

    def load(self, model_id: str) -> Any:
        """The fitted classifier (``.predict``), rebuilt from arrays only."""
        npz_bytes, manifest = self.files(model_id)
        model, _ = load_model_bytes(npz_bytes, manifest)
        return model

    def delete(self, model_id: str) -> None:
        """Delete the model's row and file together; :class:`Conflict` while a queued or running job uses
        it or while runs of it are stored (delete those first: a run without its model is unexplained)."""

        def remove(session: Session) -> list[str | None]:
            row = fetch_or_not_found(session, ModelRow, model_id, "model", field="model_id")
            refuse_if_in_use(session, model_id, field="model_id")
            runs = session.scalar(select(func.count()).select_from(Run).where(Run.model_id == model_id))
            if runs:
                raise Conflict(
                    f"{runs} stored run(s) use model {model_id}",
                    field="model_id",
                    allowed="a model without runs (DELETE /api/runs/{id} first)",
                )
            artifact = row.npz_artifact_id
            session.delete(row)
            return [artifact]

        delete_atomically(self._context, remove)

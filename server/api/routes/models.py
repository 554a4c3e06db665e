"""``/api/models``: list, detail (metrics), confusion matrix, download, upload (validated, never unpickled)."""

from __future__ import annotations

import json
import math
from typing import Annotated, Literal

from fastapi import APIRouter, Path, Query, Response

from learning.classes import CLASSES
from server.api.deps import PagingDep, ServicesDep
from server.api.routes.datasets import decode_upload
from server.api.routes.files import BINARY_RESPONSE, download
from server.api.schemas.common import PagePublic
from server.api.schemas.data import ConfusionPublic, ModelDetail, ModelPublic, UploadCreate
from server.errors import Conflict

router = APIRouter(prefix="/models", tags=["models"])
IdPath = Annotated[str, Path(min_length=1, max_length=64)]


@router.get("", response_model=PagePublic[ModelPublic])
def list_models(
    services: ServicesDep,
    paging: PagingDep,
    line: Annotated[str | None, Query(max_length=64, description="trained on a dataset of this line")] = None,
    dataset: Annotated[str | None, Query(max_length=64, description="trained on this dataset id")] = None,
) -> PagePublic[ModelPublic]:
    page = services.models.list(limit=paging.limit, offset=paging.offset, line=line, dataset=dataset)
    return PagePublic(
        items=[ModelPublic.model_validate(r) for r in page.items],
        total=page.total,
        limit=page.limit,
        offset=page.offset,
    )


@router.post("/upload", response_model=ModelDetail, status_code=201)
def upload_model(body: UploadCreate, services: ServicesDep) -> ModelDetail:
    """Upload a model pair written by ``learning.model_file.save_model`` (npz base64 + manifest object)."""
    data, manifest = decode_upload(body)
    return ModelDetail.model_validate(services.models.upload(data, manifest, name=body.name))


@router.get("/{model_id}", response_model=ModelDetail)
def get_model(model_id: IdPath, services: ServicesDep) -> ModelDetail:
    return ModelDetail.model_validate(services.models.get(model_id))


@router.get("/{model_id}/confusion", response_model=ConfusionPublic)
def get_confusion(model_id: IdPath, services: ServicesDep) -> ConfusionPublic:
    """The 18×18 confusion matrix (rows = true class) and per-class recall of the model's evaluation."""
    metrics = services.models.get(model_id).metrics
    matrix = metrics.get("confusion")
    if not matrix:
        raise Conflict(
            "the model has no confusion matrix (uploaded without metrics)", field="model_id", allowed="trained models"
        )
    recall = metrics.get("per_class_recall") or [None] * len(CLASSES)
    recall = [None if (r is None or math.isnan(r)) else float(r) for r in recall]
    return ConfusionPublic(
        classes=list(CLASSES),
        matrix=[[int(v) for v in row] for row in matrix],
        per_class_recall=recall,
        accuracy=metrics.get("accuracy"),
    )


@router.get("/{model_id}/download", response_class=Response, responses=BINARY_RESPONSE)
def download_model(
    model_id: IdPath, services: ServicesDep, file: Annotated[Literal["npz", "manifest"], Query()] = "npz"
) -> Response:
    """``file=npz`` (arrays only) or ``file=manifest`` (JSON); together they reload with ``load_model``."""
    npz, manifest = services.models.files(model_id)
    if file == "manifest":
        return download(
            json.dumps(json.loads(manifest), indent=2).encode(),
            filename=f"{model_id}.json",
            media_type="application/json",
        )
    return download(npz, filename=f"{model_id}.npz", media_type="application/octet-stream")


@router.delete("/{model_id}", status_code=204, response_class=Response)
def delete_model(model_id: IdPath, services: ServicesDep) -> Response:
    """Delete the model and its file (409 while a job uses it or runs of it are stored)."""
    services.models.delete(model_id)
    return Response(status_code=204)

"""``/api/datasets``: create from recordings or an upload, list, detail, download, export."""

from __future__ import annotations

import base64
import binascii
import json
from typing import Annotated, Literal

from fastapi import APIRouter, Path, Query, Response

from server.api.deps import PagingDep, ServicesDep
from server.api.routes.files import BINARY_RESPONSE, download
from server.api.schemas.common import PagePublic
from server.api.schemas.data import DatasetCreate, DatasetDerive, DatasetDetail, DatasetPublic, UploadCreate
from server.errors import Invalid
from server.exports import EXPORT_FORMATS, build, export_bytes
from server.exports.source import load_stored

router = APIRouter(prefix="/datasets", tags=["datasets"])
IdPath = Annotated[str, Path(min_length=1, max_length=64)]


def decode_upload(body: UploadCreate) -> tuple[bytes, str]:
    try:
        data = base64.b64decode(body.npz_base64, validate=True)
    except (binascii.Error, ValueError):
        raise Invalid("is not valid base64", field="body.npz_base64", allowed="base64 of an .npz file") from None
    return data, json.dumps(body.manifest)


@router.get("", response_model=PagePublic[DatasetPublic])
def list_datasets(
    services: ServicesDep,
    paging: PagingDep,
    line: Annotated[str | None, Query(max_length=64)] = None,
    origin: Annotated[str | None, Query(pattern="^(recordings|generation|upload|derived)$")] = None,
) -> PagePublic[DatasetPublic]:
    page = services.datasets.list(limit=paging.limit, offset=paging.offset, line=line, origin=origin)
    return PagePublic(
        items=[DatasetPublic.model_validate(r) for r in page.items],
        total=page.total,
        limit=page.limit,
        offset=page.offset,
    )


@router.post("", response_model=DatasetDetail, status_code=201)
def create_dataset(body: DatasetCreate, services: ServicesDep) -> DatasetDetail:
    """An immutable measured dataset of complete recordings' feature samples."""
    row = services.datasets.from_recordings(body.recording_ids, name=body.name, include_flagged=body.include_flagged)
    return DatasetDetail.model_validate(row)


@router.post("/upload", response_model=DatasetDetail, status_code=201)
def upload_dataset(body: UploadCreate, services: ServicesDep) -> DatasetDetail:
    """Upload a dataset pair (validated entry by entry, never unpickled)."""
    data, manifest = decode_upload(body)
    return DatasetDetail.model_validate(services.datasets.upload(data, manifest, name=body.name))


@router.get("/{dataset_id}", response_model=DatasetDetail)
def get_dataset(dataset_id: IdPath, services: ServicesDep) -> DatasetDetail:
    return DatasetDetail.model_validate(services.datasets.get(dataset_id))


@router.get("/{dataset_id}/download", response_class=Response, responses=BINARY_RESPONSE)
def download_dataset(
    dataset_id: IdPath, services: ServicesDep, file: Annotated[Literal["npz", "manifest"], Query()] = "npz"
) -> Response:
    """The stored pair as written by ``Dataset.save``: ``file=npz`` or ``file=manifest``."""
    npz, manifest = services.datasets.files(dataset_id)
    if file == "manifest":
        return download(manifest, filename=f"{dataset_id}.json", media_type="application/json")
    return download(npz, filename=f"{dataset_id}.npz", media_type="application/octet-stream")


@router.get("/{dataset_id}/export", response_class=Response, responses=BINARY_RESPONSE)
def export_dataset(
    dataset_id: IdPath,
    services: ServicesDep,
    format: Annotated[Literal["lerobot", "hdf5", "parquet", "csv", "csv-metadata"], Query()] = "parquet",
    rate: Annotated[Literal["frames", "raw"], Query()] = "frames",
) -> Response:
    """The dataset as a zipped LeRobot v3.0 folder, robomimic-style HDF5, Parquet, CSV or the CSV's sidecar
    JSON; ``rate=frames`` (15 Hz feature samples) or ``rate=raw`` (the takes' 1 kHz record)."""
    dataset, traces, _name = load_stored(services, dataset_id)
    table = build(dataset, rate, traces, dataset_id=dataset_id)
    stem = f"{dataset_id}-1khz" if rate == "raw" else dataset_id
    media_type, suffix = EXPORT_FORMATS[format]
    return download(export_bytes(table, format, stem=stem), filename=f"{stem}{suffix}", media_type=media_type)


@router.get(
    "/{dataset_id}/membership.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "PNG figure"}},
)
def membership_functions(
    dataset_id: IdPath, services: ServicesDep, label: Annotated[int, Query(ge=1, le=18)] = 7
) -> Response:
    """Fuzzy membership functions designed from the dataset's measured samples (paper Fig. 14 analogue)."""
    return Response(services.datasets.membership_png(dataset_id, label=label), media_type="image/png")


@router.post("/{dataset_id}/derive", response_model=DatasetDetail, status_code=201)
def derive_dataset(dataset_id: IdPath, body: DatasetDerive, services: ServicesDep) -> DatasetDetail:
    """Store a derived dataset; its ``meta.derived_from`` records the source, the merged datasets and every
    dropped episode (recording, case, take, sample count)."""
    row = services.datasets.derive(
        dataset_id,
        drop_episodes=body.drop_episodes,
        drop_recordings=body.drop_recordings,
        merge_with=body.merge_with,
        name=body.name,
    )
    return DatasetDetail.model_validate(row)


@router.delete("/{dataset_id}", status_code=204, response_class=Response)
def delete_dataset(dataset_id: IdPath, services: ServicesDep) -> Response:
    """Delete the dataset and its files (409 while a queued or running job uses it)."""
    services.datasets.delete(dataset_id)
    return Response(status_code=204)

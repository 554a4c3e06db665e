"""Datasets: immutable :class:`learning.dataset.Dataset` objects stored as npz + manifest artifacts.

A dataset is built from complete recordings (their 15 Hz feature samples in the DB), produced by a
generation job, or uploaded; it is never modified afterwards (no update route exists).
"""

from __future__ import annotations

import builtins
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from learning.dataset import MAX_SAMPLES, Dataset, check_n_samples
from learning.fuzzy import FuzzyRuleBase, plot_membership_functions
from server.db.models import SAMPLE_COLUMNS, Artifact, DatasetRow, FeatureSample, Recording
from server.errors import Invalid, NotFound
from server.services.common import (
    Page,
    ServiceContext,
    check_ids,
    check_int,
    check_name,
    domain_errors,
    fetch_or_not_found,
    newest_first_page,
)
from server.services.deletion import delete_atomically, refuse_if_in_use


class DatasetService:
    """Create (from recordings, a job's result or an upload), read, list and load datasets."""

    def __init__(self, service_context: ServiceContext) -> None:
        self._context = service_context

    # ---- writing ---------------------------------------------------------------------------------
    def store(
        self,
        dataset: Dataset,
        *,
        origin: str,
        name: str | None = None,
        job_id: str | None = None,
        session: Session | None = None,
        field: str = "dataset",
    ) -> DatasetRow:
        """Write ``dataset`` to the artifact store and insert its row (in ``session`` when given).

        Every way a dataset is made ends here, so the size bounds are enforced here: raises
        :class:`Invalid` naming ``field`` (the request field that set the size) for an empty dataset or
        one :meth:`Dataset.load` would refuse (more than :data:`MAX_SAMPLES` rows, or too many bytes),
        before anything is written.
        """
        if len(dataset) == 0:
            raise Invalid("a dataset needs at least one sample", field=field, allowed=f"1..{MAX_SAMPLES} samples")
        with domain_errors():
            dataset.check_storable(field=field)
        name = check_name(name, str(dataset.meta.get("name") or f"{origin} dataset"))
        store = self._context.store
        with store.scratch_dir() as scratch:
            dataset.save(scratch / "dataset")
            with self._context.db.joined(session) as s:
                npz = store.adopt(s, "dataset", scratch / "dataset.npz")
                manifest = store.adopt(s, "dataset", scratch / "dataset.json")
                lines = sorted(set(dataset.line.tolist()))
                row = DatasetRow(
                    name=name,
                    origin=origin,
                    line_name=lines[0] if len(lines) == 1 else "+".join(lines)[:64],
                    n_samples=len(dataset),
                    n_measured=int(np.sum(dataset.source == "measured")),
                    n_virtual=int(np.sum(dataset.source == "virtual")),
                    n_flagged=int(dataset.flagged.sum()),
                    meta=dataset.meta,
                    npz_artifact_id=npz.id,
                    manifest_artifact_id=manifest.id,
                    job_id=job_id,
                )
                s.add(row)
                s.flush()
                return row

    def from_recordings(
        self, recording_ids: list[str], *, name: str | None = None, include_flagged: bool = True
    ) -> DatasetRow:
        """A measured dataset of the feature samples of complete recordings, in the given order."""
        ids = check_ids("recording_ids", recording_ids, max_items=1000)
        with self._context.db.read() as session:
            recordings = {r.id: r for r in session.scalars(select(Recording).where(Recording.id.in_(ids)))}
            for rid in ids:
                if rid not in recordings:
                    raise NotFound(f"no recording {rid!r}", field="recording_ids")
                if recordings[rid].status != "complete":
                    raise Invalid(
                        f"recording {rid} is {recordings[rid].status}",
                        field="recording_ids",
                        allowed="complete recordings",
                    )
            # Counted before the rows are fetched: an oversized request costs one COUNT, not the rows.
            counted = select(func.count()).select_from(FeatureSample).where(FeatureSample.recording_id.in_(ids))
            if not include_flagged:
                counted = counted.where(FeatureSample.flagged.is_(False))
            with domain_errors():
                check_n_samples(int(session.scalar(counted) or 0), field="recording_ids")
            samples = session.execute(
                select(FeatureSample.recording_id, *SAMPLE_COLUMNS)
                .where(FeatureSample.recording_id.in_(ids))
                .order_by(FeatureSample.recording_id, FeatureSample.index)
            ).all()
        by_recording: dict[str, list[Any]] = {rid: [] for rid in ids}
        for sample in samples:
            if include_flagged or not sample.flagged:
                by_recording[sample.recording_id].append(sample)
        rows = [s for rid in ids for s in by_recording[rid]]
        if not rows:
            raise Invalid(
                "the recordings hold no usable samples",
                field="recording_ids",
                allowed="recordings with feature samples",
            )
        lines = {r.line_name for r in recordings.values()}
        params: dict[str, Any] = {}
        for rid in ids:  # one name, one line: provenance must never hold two lines under one name
            recording = recordings[rid]
            first = params.setdefault(recording.line_name, recording.line_params)
            if first != recording.line_params:
                raise Invalid(
                    f"recording {rid} was made on another line named {recording.line_name!r} (different parameters)",
                    field="recording_ids",
                    allowed="recordings whose line names each stand for one set of parameters",
                )
        meta: dict[str, Any] = {
            "name": name or f"probe {'+'.join(sorted(lines))}",
            "origin": "recordings",
            "recording_ids": ids,
            "lines": params,
            "seeds": {rid: recordings[rid].seed for rid in ids},
            "operators": {rid: recordings[rid].operator for rid in ids},
            "include_flagged": include_flagged,
        }
        if len(lines) == 1:
            meta["line"] = next(iter(recordings.values())).line_params  # what generation reads as the source line
        for key in ("protocol", "code_version"):  # one value when every take shares it, else one per take
            values = {rid: (recordings[rid].meta or {}).get(key) for rid in ids}
            distinct = {json.dumps(v, sort_keys=True) for v in values.values()}
            meta[key] = next(iter(values.values())) if len(distinct) == 1 else values
        with domain_errors():
            dataset = Dataset(
                X=np.array([[s.fx_N, s.fy_N, s.fz_N, s.mx_Nm, s.mz_Nm] for s in rows], dtype=np.float64),
                y=np.array([s.label for s in rows], dtype=np.int64),
                line=np.array([recordings[s.recording_id].line_name for s in rows], dtype=str),
                case=np.array([recordings[s.recording_id].case for s in rows], dtype=np.int64),
                recording=np.array([s.recording_id for s in rows], dtype=str),
                time_s=np.array([s.time_s for s in rows], dtype=np.float64),
                source=np.full(len(rows), "measured"),
                flagged=np.array([bool(s.flagged) for s in rows], dtype=bool),
                meta=meta,
            )
        return self.store(dataset, origin="recordings", name=meta["name"], field="recording_ids")

    def upload(self, npz_bytes: bytes, manifest_json: str | bytes, *, name: str | None = None) -> DatasetRow:
        """Store an uploaded dataset pair after full validation (never unpickled)."""
        with domain_errors("upload"):
            dataset = Dataset.from_bytes(npz_bytes, manifest_json)
        return self.store(dataset, origin="upload", name=name, field="upload.npz[X]")

    # ---- reading ---------------------------------------------------------------------------------
    def list(
        self, *, limit: int = 50, offset: int = 0, line: str | None = None, origin: str | None = None
    ) -> Page[DatasetRow]:
        where = [
            clause
            for value, clause in ((line, DatasetRow.line_name == line), (origin, DatasetRow.origin == origin))
            if value is not None
        ]
        return newest_first_page(self._context.db, DatasetRow, limit=limit, offset=offset, where=where)

    def get(self, dataset_id: str, *, field: str = "dataset_id") -> DatasetRow:
        """The stored row of ``dataset_id``; :class:`NotFound` names ``field`` (the caller's request field)."""
        with self._context.db.read() as session:
            return fetch_or_not_found(session, DatasetRow, dataset_id, "dataset", field=field)

    def files(self, dataset_id: str) -> tuple[bytes, bytes]:
        """The stored ``(npz bytes, manifest bytes)``, checksums verified."""
        row = self.get(dataset_id)
        with self._context.db.read() as session:
            npz = session.get_one(Artifact, row.npz_artifact_id)
            manifest = session.get_one(Artifact, row.manifest_artifact_id)
        return self._context.store.read_bytes(npz), self._context.store.read_bytes(manifest)

    def load(self, dataset_id: str) -> Dataset:
        """The dataset object, validated on load."""
        npz, manifest = self.files(dataset_id)
        return Dataset.from_bytes(npz, manifest)

    def load_many(self, dataset_ids: builtins.list[str], *, field: str = "dataset_ids") -> builtins.list[Dataset]:
        ids = check_ids(field, dataset_ids)
        for dataset_id in ids:
            try:
                self.get(dataset_id)
            except NotFound:
                raise NotFound(f"no dataset {dataset_id!r}", field=field) from None
        return [self.load(dataset_id) for dataset_id in ids]

    def membership_png(self, dataset_id: str, *, label: int = 7) -> bytes:
        """PNG of the fuzzy membership functions designed from the dataset's unflagged measured samples
        (paper Fig. 14 analogue) for rule ``label`` 1..18."""
        check_int("label", label, 1, 18)
        dataset = self.load(dataset_id)
        keep = (dataset.source == "measured") & ~dataset.flagged
        with self._context.store.scratch_dir() as scratch, domain_errors("dataset"):
            rule_base = FuzzyRuleBase.from_measurements(dataset.X[keep], dataset.y[keep])
            path = plot_membership_functions(rule_base, scratch / "membership.png", label=label)
            return Path(path).read_bytes()

    # ---- deleting and deriving -------------------------------------------------------------------
    def delete(self, dataset_id: str) -> None:
        """Delete the dataset's row and files together (:class:`Conflict` while a queued or running job
        uses it). Models trained on it keep its id in their ``dataset_ids`` as provenance."""

        def remove(session: Session) -> builtins.list[str | None]:
            # Locked first: on PostgreSQL this waits for a job being inserted on the dataset
            # (deletion.require_rows), so the in-use check below sees it.
            row = fetch_or_not_found(session, DatasetRow, dataset_id, "dataset", field="dataset_id", lock=True)
            refuse_if_in_use(session, dataset_id, field="dataset_id")
            artifacts: builtins.list[str | None] = [row.npz_artifact_id, row.manifest_artifact_id]
            session.delete(row)
            return artifacts

        delete_atomically(self._context, remove)

    def derive(
        self,
        dataset_id: str,
        *,
        drop_episodes: Sequence[int] | None = None,
        drop_recordings: Sequence[str] | None = None,
        merge_with: Sequence[str] | None = None,
        name: str | None = None,
    ) -> DatasetRow:
        """A new dataset: this one's samples less the dropped episodes (indices of its 15 Hz export, one
        per take) and recordings, followed by the samples of ``merge_with`` datasets.

        The new dataset's ``meta["derived_from"]`` lists the sources and every dropped episode (recording,
        case, take, sample count). Raises :class:`Invalid` naming ``drop_episodes`` / ``drop_recordings``
        for indices or ids that are not in the dataset, or when nothing would be left; naming
        ``merge_with`` for a repeated id, the dataset's own id (either would duplicate samples; merge the
        derived dataset again to repeat on purpose) or a result of more than :data:`MAX_SAMPLES` samples,
        which is checked from the stored counts before any merged dataset is loaded.
        """
        from server.exports.record import build_frames  # the episode cut of the exports, one definition

        self.get(dataset_id)  # a missing source is reported first, as before
        merge_ids = check_ids("merge_with", merge_with) if merge_with else []
        if dataset_id in merge_ids:
            raise Invalid(
                f"holds the derived dataset's own id {dataset_id!r}",
                field="merge_with",
                allowed="ids of other datasets",
            )
        merge_rows = [self._merge_row(merge_id) for merge_id in merge_ids]
        source = self.load(dataset_id)
        table = build_frames(source, {})
        drop_episodes = tuple(dict.fromkeys(drop_episodes or ()))
        drop_recordings = tuple(dict.fromkeys(drop_recordings or ()))
        n_episodes = len(table.episodes)
        for index in drop_episodes:
            if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < n_episodes:
                raise Invalid(f"{index!r} is not an episode", field="drop_episodes", allowed=f"0..{n_episodes - 1}")
        unknown = [r for r in drop_recordings if r not in set(source.recording.tolist())]
        if unknown:
            raise Invalid(
                f"{unknown[0]!r} is not a recording of the dataset",
                field="drop_recordings",
                allowed="recording ids of the dataset's samples",
            )
        keep_rows = np.ones(len(source), dtype=bool)
        order = np.asarray(table.dataset_rows)  # the dataset row of each frame
        dropped = []
        for episode in table.episodes:
            if episode.index in drop_episodes or episode.recording in drop_recordings:
                keep_rows[order[episode.start : episode.stop]] = False
                dropped.append(
                    {
                        "episode": episode.index,
                        "recording": episode.recording,
                        "case": episode.case,
                        "take": episode.take,
                        "n_samples": episode.length,
                    }
                )
        with domain_errors():  # from the stored counts: an oversized merge loads nothing
            check_n_samples(int(keep_rows.sum()) + sum(r.n_samples for r in merge_rows), field="merge_with")
        merged = [self.load(r.id) for r in merge_rows]
        if not keep_rows.any() and not any(len(d) for d in merged):
            raise Invalid("nothing would be left", field="drop_episodes", allowed="keep at least one sample")
        derived_from = {
            "dataset_id": dataset_id,
            "merged_with": merge_ids,
            "dropped_episodes": dropped,
            "dropped_recordings": builtins.list(drop_recordings),
        }
        meta = dict(source.meta, name=name or f"{source.meta.get('name') or dataset_id} (derived)")
        meta["derived_from"] = derived_from
        if merged:
            meta["merged_meta"] = [d.meta for d in merged]
        with domain_errors("dataset"):
            parts = [source.subset(keep_rows)] if keep_rows.any() else []
            _describe_lines(meta, parts + merged, [source.meta] + [d.meta for d in merged])
            dataset = Dataset.concat(parts + merged, meta=meta)
        return self.store(dataset, origin="derived", name=meta["name"], field="merge_with")

    def _merge_row(self, dataset_id: str) -> DatasetRow:
        try:
            return self.get(dataset_id)
        except NotFound:
            raise NotFound(f"no dataset {dataset_id!r}", field="merge_with") from None


def _describe_lines(meta: dict[str, Any], parts: builtins.list[Dataset], metas: builtins.list[dict[str, Any]]) -> None:
    """Make ``meta["line"]`` / ``meta["lines"]`` describe the lines of ``parts`` (in place).

    ``meta.line`` is what generation reads as the source line, so it is kept only when the derived samples
    are of one line, and is then that line's parameters (a merge can replace the source's line); the
    parameters of every line found in the sources' metadata go in ``meta.lines``, as for a dataset built
    from recordings.
    """
    params: dict[str, Any] = {}
    for source_meta in metas:
        line = source_meta.get("line")
        if isinstance(line, dict) and isinstance(line.get("name"), str):
            params.setdefault(line["name"], line)
        lines = source_meta.get("lines")
        if isinstance(lines, dict):
            for line_name, line_params in lines.items():
                params.setdefault(line_name, line_params)
    names = sorted({name for part in parts for name in part.line.tolist()})
    meta.pop("line", None)
    if len(names) == 1 and isinstance(params.get(names[0]), dict):
        meta["line"] = params[names[0]]
    meta["lines"] = {name: params[name] for name in names if name in params}

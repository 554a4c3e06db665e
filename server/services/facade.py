"""The :class:`Services` facade: the one service layer behind the CLI, the REST API and the studio.

Built from :class:`~server.settings.Settings`; nothing is created at import time. ``start()`` runs the job
manager (its crash reconciler first) and marks takes left open by a previous process incomplete;
``close()`` stops jobs and releases the database.
"""

from __future__ import annotations

import json
from typing import Any

from learning.dataset import MAX_SAMPLES
from server.db.base import new_id
from server.db.models import Artifact, DatasetRow
from server.db.session import Database
from server.errors import Invalid, NotFound
from server.jobs import JobManager, executor_from_settings
from server.services.common import ServiceContext, check_float, check_ids, check_int
from server.services.datasets import DatasetService
from server.services.deletion import require_rows
from server.services.jobs import register_jobs
from server.services.line_types import LineTypeService, refuse_other_parameters_in
from server.services.models import ModelService
from server.services.preflight import check_source_line, check_training_classes
from server.services.recordings import RecordingService
from server.services.runs import RunService
from server.services.studies import StudyService
from server.services.sweeps import SweepService
from server.settings import Settings
from server.storage import ArtifactStore
from server.workflows.generation import check_calibration
from server.workflows.seeds import MAX_SEED
from sim.contact_state import N_CLASSES as N_CASES


class Services:
    """Every user action, grouped by resource.

    Attributes:
        settings, db, store: configuration, database and artifact store.
        jobs: the durable :class:`server.jobs.JobManager` (status, progress, cancel).
        line_types, recordings, datasets, models, runs, sweeps, studies: the resource services.
        training / generation / recording: job starters (see :meth:`start_training` and friends).
    """

    def __init__(self, settings: Settings, *, db: Database | None = None, executor: Any = None) -> None:
        self.settings = settings
        self.db = db or Database.from_settings(settings)
        self.store = ArtifactStore(settings.artifacts_dir)
        if executor is None:
            executor = executor_from_settings(settings)
        self.jobs = JobManager(self.db, executor=executor)
        service_context = ServiceContext(settings=settings, db=self.db, store=self.store, jobs=self.jobs)
        self.line_types = LineTypeService(service_context)
        self.recordings = RecordingService(service_context, self.line_types)
        self.datasets = DatasetService(service_context)
        self.models = ModelService(service_context)
        self.runs = RunService(service_context, self.line_types, self.models)
        self.sweeps = SweepService(service_context, self.line_types, self.models)
        self.studies = StudyService(service_context, self.line_types)
        register_jobs(
            self.jobs,
            db=self.db,
            dataset_service=self.datasets,
            model_service=self.models,
            recording_service=self.recordings,
            run_service=self.runs,
            sweep_service=self.sweeps,
            study_service=self.studies,
        )
        self._started = False

    def start(self) -> None:
        """Start the job manager (reconciling jobs lost by a crash) and close abandoned takes."""
        if self._started:
            return
        self.jobs.start()
        self.recordings.mark_abandoned()
        self._started = True

    def close(self) -> None:
        """Stop running jobs and release the database (idempotent)."""
        if self._started:
            self.jobs.shutdown()
            self._started = False
        self.db.dispose()

    # ---- job starters (the studio and the API call these) ----------------------------------------
    def start_training(
        self,
        dataset_ids: list[str],
        *,
        n_prototypes: int = 30,
        learning_rate: float = 0.01,
        epochs: int = 100,
        seed: int = 0,
        name: str | None = None,
    ) -> Any:
        """Queue a training job; its result holds ``model_id`` and ``accuracy``. Returns the JobInfo.

        Raises :class:`Invalid` naming ``dataset_ids`` when the datasets hold fewer classes than training
        needs or more than :data:`learning.dataset.MAX_SAMPLES` samples together (training holds them all in
        memory at once), :class:`NotFound` naming ``dataset_ids`` for a missing one (checked again in the job's
        insert transaction, so a concurrent delete cannot slip in between: one of the two is refused).
        """
        ids = check_ids("dataset_ids", dataset_ids)
        rows = [self.datasets.get(dataset_id, field="dataset_ids") for dataset_id in ids]
        check_training_classes([self._class_counts(row, field="dataset_ids") for row in rows])
        total = sum(row.n_samples for row in rows)
        if total > MAX_SAMPLES:
            raise Invalid(
                f"the datasets hold {total} samples together, more than training takes",
                field="dataset_ids",
                allowed=f"<= {MAX_SAMPLES} samples in all",
            )
        params = {
            "dataset_ids": ids,
            "n_prototypes": check_int("n_prototypes", n_prototypes, 18, 1000),
            "learning_rate": check_float("learning_rate", learning_rate, 1e-6, 1.0),
            "epochs": check_int("epochs", epochs, 1, 2000),
            "seed": check_int("seed", seed, 0, MAX_SEED),
            "name": name,
        }
        return self.jobs.submit(
            "training",
            params,
            check=lambda session: require_rows(session, DatasetRow, ids, "dataset", field="dataset_ids"),
        )

    def start_generation(
        self,
        source_dataset_id: str,
        target_line: Any,
        *,
        n_samples: int = 5400,
        seed: int = 0,
        calibration_dataset_id: str | None = None,
        name: str | None = None,
    ) -> Any:
        """Queue a fuzzy generation job; its result holds ``dataset_id``. Returns the JobInfo.

        Raises :class:`Invalid` naming ``source_dataset_id`` when the source does not record its line type;
        the datasets' existence is checked again in the job's insert transaction (see :meth:`start_training`).
        """
        check_source_line(self.datasets.get(source_dataset_id, field="source_dataset_id").meta)
        target = self.line_types.resolve(target_line, field="target_line")
        if calibration_dataset_id is not None:
            row = self.datasets.get(calibration_dataset_id, field="calibration_dataset_id")
            check_calibration(
                self._manifest(row, field="calibration_dataset_id"), target, field="calibration_dataset_id"
            )
        params = {
            "source_dataset_id": source_dataset_id,
            "target_line": target.to_dict(),
            "n_samples": check_int("n_samples", n_samples, 18, 100_000),
            "seed": check_int("seed", seed, 0, MAX_SEED),
            "calibration_dataset_id": calibration_dataset_id,
            "name": name,
        }

        def inputs_exist(session: Any) -> None:
            require_rows(session, DatasetRow, [source_dataset_id], "dataset", field="source_dataset_id")
            if calibration_dataset_id is not None:
                require_rows(session, DatasetRow, [calibration_dataset_id], "dataset", field="calibration_dataset_id")

        return self.jobs.submit("generation", params, check=inputs_exist)

    def _class_counts(self, row: DatasetRow, *, field: str) -> dict[str, int] | None:
        """The stored manifest's ``counts_per_class`` of the dataset ``row``, or None when it has none."""
        counts = self._manifest(row, field=field).get("counts_per_class")
        return counts if isinstance(counts, dict) else None

    def _manifest(self, row: DatasetRow, *, field: str) -> dict[str, Any]:
        """The stored JSON manifest of the dataset ``row`` (rewritten from the data at upload, so it can be
        trusted; {} when it is not an object). Reads the small manifest, never the npz."""
        with self.db.read() as session:
            artifact = session.get(Artifact, row.manifest_artifact_id)
            try:
                if artifact is None:  # deleted since the row was read
                    raise NotFound("its manifest is gone", field=field)
                manifest = json.loads(self.store.read_bytes(artifact))
            except NotFound:
                raise NotFound(f"no dataset {row.id!r}", field=field) from None
        return manifest if isinstance(manifest, dict) else {}

    def start_recording(
        self, line: Any, *, cases: list[int] | None = None, seed: int = 0, build_dataset: bool | None = None
    ) -> Any:
        """Queue scripted probe takes of ``cases`` (default all 18) on ``line``. Returns the JobInfo.

        A whole protocol (all 18 cases) also builds its dataset unless ``build_dataset`` is False.
        """
        line_type = self.line_types.resolve(line)
        numbers = list(range(1, N_CASES + 1)) if cases is None else cases
        if not isinstance(numbers, list) or not numbers or len(numbers) > N_CASES:
            raise Invalid("must list 1..18 cases", field="cases", allowed="1..18 distinct cases in 1..18")
        numbers = list(dict.fromkeys(check_int("cases", c, 1, N_CASES) for c in numbers))
        whole = len(numbers) == N_CASES
        params = {
            "line": line_type.to_dict(),
            "cases": numbers,
            "seed": check_int("seed", seed, 0, MAX_SEED),
            "group_id": new_id("grp"),
            "build_dataset": whole if build_dataset is None else bool(build_dataset),
        }
        return self.jobs.submit(
            "recording",
            params,
            check=lambda session: refuse_other_parameters_in(session, [line_type], field="line.name"),
        )

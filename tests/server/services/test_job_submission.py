"""Starting a job checks its inputs in the job's own insert transaction (no start/delete race), and a probe
job that fails before recording anything leaves no empty recordings behind."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

from learning.dataset import Dataset
from learning.errors import InvalidInputError
from server.db.migrate import upgrade
from server.errors import Conflict, Invalid, NotFound
from server.services import Services, deletion, tasks
from server.services.datasets import DatasetService
from sim.catalog import get_line
from sim.errors import SimError
from tests.server.api_support import synthetic_dataset, wait_job


@pytest.fixture
def idle_services(settings) -> Iterator[Services]:
    """Services whose job manager is not started: a submitted job stays queued (what a busy server does)."""
    services = Services(settings)
    upgrade(services.db.engine)
    try:
        yield services
    finally:
        services.close()


def _delete_in_the_window(
    monkeypatch, services: Services, dataset_id: str, window: str
) -> dict[str, BaseException | None]:
    """Run ``DELETE dataset`` from another thread right after one of the start's existence checks passes.

    ``window`` "read": after ``DatasetService.get`` (a plain read, outside the job's transaction: before this
    fix the only check); "insert": after ``deletion.require_rows``, inside the job's insert transaction. The
    thread is given a second to finish; inside the job's write transaction it cannot (SQLite's write lock is
    held), so it runs on once the job is committed and must then see the job.
    """
    outcome: dict[str, BaseException | None] = {}
    threads: list[threading.Thread] = []

    def delete() -> None:
        try:
            services.datasets.delete(dataset_id)
            outcome["delete"] = None
        except BaseException as exc:  # recorded for the assertion
            outcome["delete"] = exc

    def race() -> None:
        if threads:
            return
        thread = threading.Thread(target=delete)
        threads.append(thread)
        thread.start()
        thread.join(timeout=1.0)

    real_get, real_require = DatasetService.get, deletion.require_rows

    def get(self, row_id, **kwargs):
        row = real_get(self, row_id, **kwargs)
        if window == "read":
            race()
        return row

    def require(*args, **kwargs):
        real_require(*args, **kwargs)
        if window == "insert":
            race()

    monkeypatch.setattr(DatasetService, "get", get)
    monkeypatch.setattr(deletion, "require_rows", require)
    monkeypatch.setattr("server.services.facade.require_rows", require, raising=False)
    outcome["threads"] = threads  # type: ignore[assignment]
    return outcome


@pytest.mark.parametrize("window", ["read", "insert"])
@pytest.mark.parametrize("kind", ["training", "generation"])
def test_a_start_and_a_delete_of_its_dataset_are_never_both_accepted(monkeypatch, idle_services, kind, window):
    services = idle_services
    dataset_id = services.datasets.store(synthetic_dataset(per_class=3), origin="upload").id
    outcome = _delete_in_the_window(monkeypatch, services, dataset_id, window)
    started = None
    try:
        if kind == "training":
            started = services.start_training([dataset_id], epochs=1)
        else:
            started = services.start_generation(dataset_id, "B", n_samples=90)
    except NotFound as exc:
        outcome["start"] = exc
    for thread in outcome.pop("threads"):  # type: ignore[union-attr]
        thread.join(timeout=30)
    assert "delete" in outcome, "the forced interleaving did not happen"
    deleted = outcome["delete"] is None
    assert started is not None or deleted, "one of the two must win"
    assert not (started is not None and deleted), "a job was queued on a dataset that was deleted"
    if window == "insert":  # the delete came while the job was being inserted: the job wins, the delete is a 409
        assert started is not None
    if started is not None:
        assert isinstance(outcome["delete"], Conflict) and started.id in str(outcome["delete"])


def test_a_probe_job_that_fails_before_recording_leaves_no_recordings(monkeypatch, services):
    def fails(**_):
        raise SimError("inverse kinematics of left/ft did not converge")

    monkeypatch.setattr(tasks, "record_case_task", fails)
    info = wait_job(services, services.start_recording("A", cases=[1, 2]).id)
    assert info.state.value == "failed" and "inverse kinematics" in (info.error or "")
    assert services.recordings.list().total == 0


def test_a_missing_dataset_is_named_by_the_request_field_that_gave_it(idle_services):
    services = idle_services
    source = services.datasets.store(synthetic_dataset(per_class=3), origin="upload").id
    with pytest.raises(NotFound) as missing:
        services.start_training([source, "ds_missing"], epochs=1)
    assert missing.value.field == "dataset_ids"
    with pytest.raises(NotFound) as missing:
        services.start_generation("ds_missing", "B", n_samples=90)
    assert missing.value.field == "source_dataset_id"
    with pytest.raises(NotFound) as missing:
        services.start_generation(source, "B", n_samples=90, calibration_dataset_id="ds_missing")
    assert missing.value.field == "calibration_dataset_id"
    assert services.jobs.count() == 0


def test_a_calibration_that_cannot_calibrate_the_target_is_refused_at_submission(idle_services):
    services = idle_services
    line_a = get_line("A").to_dict()
    probe_a = synthetic_dataset(per_class=3)
    probe_a = Dataset.from_arrays(probe_a.X, probe_a.y, line="A", recording="r", meta={"line": line_a})
    source = services.datasets.store(probe_a, origin="upload").id
    virtual = Dataset.from_arrays(probe_a.X, probe_a.y, line="B", recording="v", source="virtual")
    for calibration, says in ((probe_a, "recorded on line 'A'"), (virtual, "no unflagged measured")):
        calibration_id = services.datasets.store(calibration, origin="upload").id
        with pytest.raises(InvalidInputError) as refused:
            services.start_generation(source, "B", n_samples=90, calibration_dataset_id=calibration_id)
        assert refused.value.field == "calibration_dataset_id" and says in str(refused.value)
    assert services.jobs.count() == 0


def test_training_refuses_datasets_that_together_exceed_the_sample_limit(monkeypatch, idle_services):
    services = idle_services
    dataset = synthetic_dataset(per_class=3)
    first = services.datasets.store(dataset, origin="upload").id
    second = services.datasets.store(dataset, origin="upload").id
    monkeypatch.setattr("server.services.facade.MAX_SAMPLES", 2 * len(dataset.y) - 1)
    services.start_training([first], epochs=1)  # one alone is within the limit
    with pytest.raises(Invalid) as refused:
        services.start_training([first, second], epochs=1)
    assert refused.value.field == "dataset_ids" and str(2 * len(dataset.y) - 1) in (refused.value.allowed or "")
    assert services.jobs.count() == 1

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
from tests.server.api_support import make_settings, synthetic_dataset, wait_job
from tests.server.jobs_db import PG_ENV, postgres_schema_url, postgres_url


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


def test_one_new_line_name_with_two_sets_of_parameters_cannot_both_be_queued(monkeypatch, idle_services):
    """Two clients send the same new inline name with other parameters at the same moment: both pass the
    request-time check (no recording exists yet), so the job's insert transaction must refuse the second."""
    from server.services.line_types import LineTypeService
    from tests.server.api.test_api_line_types import CUSTOM

    services = idle_services
    monkeypatch.setattr(LineTypeService, "_refuse_other_parameters", lambda self, line, field: None)
    first = services.start_recording(dict(CUSTOM), cases=[1])
    with pytest.raises(Conflict) as refused:
        services.start_recording(dict(CUSTOM, friction=0.5), cases=[2])
    assert refused.value.field == "line.name" and first.id in str(refused.value)
    with pytest.raises(Conflict):  # nor can a take, a sweep or a stored line type take the name meanwhile
        services.recordings.start(dict(CUSTOM, friction=0.5), 3, operator="scripted")
    with pytest.raises(Conflict):
        services.line_types.create(dict(CUSTOM, clearance_mm=1.5))
    assert services.jobs.count() == 1
    services.start_recording(dict(CUSTOM), cases=[2])  # the same parameters share the name
    services.start_recording(dict(CUSTOM, name="C-20b", friction=0.5), cases=[2])  # or a new name
    assert services.jobs.count() == 3


@pytest.fixture(params=["sqlite", "postgresql"])
def idle_services_on(request, tmp_path) -> Iterator[Services]:
    """Idle services on a temporary SQLite file, or on a private schema of the PostgreSQL test server."""
    if request.param == "sqlite":
        services = Services(make_settings(tmp_path))
        upgrade(services.db.engine)
        yield services
        services.close()
        return
    url = postgres_url()
    if url is None:
        pytest.skip(f"{PG_ENV} is not set (PostgreSQL variant)")
    with postgres_schema_url(url, prefix="lines_test") as schema_url:
        services = Services(make_settings(tmp_path, database_url=schema_url))
        try:
            upgrade(services.db.engine)
            yield services
        finally:
            services.close()


def _race(services: Services, lines: list[dict]) -> list[str]:
    """Submit a recording job for each inline line at the same moment, one thread each; their outcomes."""
    barrier = threading.Barrier(len(lines))
    outcomes: list[str] = []

    def submit(line: dict) -> None:
        barrier.wait()
        try:
            services.start_recording(line, cases=[1])
            outcomes.append("queued")
        except Conflict:
            outcomes.append("409")

    threads = [threading.Thread(target=submit, args=(line,)) for line in lines]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=30)
    return outcomes


def test_two_clients_racing_one_new_name_with_two_parameter_sets_never_both_win(monkeypatch, idle_services_on):
    """The same race with real concurrency, on both databases: PostgreSQL's READ COMMITTED lets two insert
    transactions pass the same check unless the name is locked (both were accepted in 3 of 5 tries without)."""
    from server.services.line_types import LineTypeService
    from tests.server.api.test_api_line_types import CUSTOM

    monkeypatch.setattr(LineTypeService, "_refuse_other_parameters", lambda self, line, field: None)
    for trial in range(5):
        lines = [dict(CUSTOM, name=f"race-{trial}", friction=friction) for friction in (0.25, 0.5)]
        outcomes = _race(idle_services_on, lines)
        assert sorted(outcomes) == ["409", "queued"], f"try {trial}: {outcomes}"

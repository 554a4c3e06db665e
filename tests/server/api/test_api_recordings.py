"""Recordings: live chunked takes through the services, read, exported and discarded through the API."""

from __future__ import annotations

import io
import socket

import numpy as np
import pytest

from server.db.models import Recording
from server.errors import Conflict, Invalid
from server.jobs.owner import current_owner
from sim.contact_state import motion_of as case_signs
from sim.contact_state import window_bounds
from sim.protocol import ProbeProtocol


def _stream(n: int, case: int, *, start_s: float = 0.0, seed: int = 0) -> dict[str, np.ndarray]:
    """A take that obeys ``case``: pushes 2 mm in the case's x/z direction, roll ±3° (paper frame)."""
    dx, dz, dphi = case_signs(case)
    rng = np.random.default_rng(seed)
    wrench = rng.normal(0.0, 0.1, size=(n, 6)) + np.array([dx, -1.0, dz, 0.1, 0.0, 0.05])
    offset = np.tile([dx * 0.002, 0.0, dz * 0.002], (n, 1))
    return {
        "time_s": start_s + np.arange(n) / 1000.0,
        "wrench": wrench,
        "line_offset_m": offset,
        "sleeve_roll_rad": np.full(n, np.radians(3.0) * dphi),
        "tip_pos_m": np.zeros((n, 3)),
    }


def _windows(n_steps: int) -> int:
    """Samples of one take of ``n_steps`` 1 kHz steps under the default protocol (settling excluded)."""
    return len(window_bounds(n_steps - ProbeProtocol().settle_steps))


def test_live_take_in_chunks_becomes_samples_and_a_dataset(services, client):
    take = services.recordings.start("A", 7, meta={"operator": "test"})
    assert take.status == "recording"
    for i in range(3):
        services.recordings.append_chunk(take.id, _stream(2000, 7, start_s=2.0 * i, seed=i))
    done = services.recordings.finish(take.id)
    # 6000 steps at 1 kHz, the first second settling -> 75 complete 15 Hz windows.
    assert done.status == "complete" and done.n_samples == _windows(6000) == 75 and done.n_flagged == 0
    detail = client.get(f"/api/recordings/{take.id}").json()
    assert detail["has_trace"] and detail["case"] == 7 and detail["line_params"]["name"] == "A"
    samples = client.get(f"/api/recordings/{take.id}/samples").json()
    assert len(samples["X"]) == 75 and set(samples["label"]) == {7}
    trace = np.load(io.BytesIO(client.get(f"/api/recordings/{take.id}/trace").content), allow_pickle=False)
    assert trace["wrench"].shape == (6000, 6)

    response = client.post("/api/datasets", json={"recording_ids": [take.id], "name": "one case"})
    assert response.status_code == 201, response.text
    dataset = services.datasets.load(response.json()["id"])
    assert len(dataset) == 75 and set(dataset.y.tolist()) == {7} and dataset.meta["line"]["name"] == "A"
    # The chunks are gone once the trace is joined; only the trace remains for this take.
    assert services.recordings.trace(take.id)["time_s"].shape == (6000,)


def test_audit_flags_a_take_that_contradicts_its_case(services):
    take = services.recordings.start("A", 7)
    services.recordings.append_chunk(take.id, _stream(3000, 12))  # pushes the wrong way
    done = services.recordings.finish(take.id)
    assert done.n_samples == _windows(3000) == 30 and done.n_flagged == 30


def test_aborted_and_abandoned_takes_end_incomplete_and_cannot_be_used(services, client):
    aborted = services.recordings.start("B", 1)
    services.recordings.append_chunk(aborted.id, _stream(500, 1))
    assert services.recordings.abort(aborted.id, "browser closed").status == "incomplete"
    with pytest.raises(Conflict):
        services.recordings.append_chunk(aborted.id, _stream(10, 1))
    lost = services.recordings.start("B", 2)
    alive = services.recordings.start("B", 3)
    with services.db.write() as session:
        # The first take's process is gone (no such pid on this host); the second belongs to a live process.
        session.get(Recording, lost.id).owner = f"{socket.gethostname()}:{2**22 + 7}:0:gone"
        session.get(Recording, alive.id).owner = str(current_owner())
    assert services.recordings.mark_abandoned() == 1
    assert services.recordings.get(lost.id).status == "incomplete"
    assert services.recordings.get(alive.id).status == "recording"
    response = client.post("/api/datasets", json={"recording_ids": [aborted.id]})
    assert response.status_code == 422 and response.json()["field"] == "recording_ids"
    assert client.get(f"/api/recordings/{aborted.id}/trace").status_code == 409
    listing = client.get("/api/recordings", params={"status": "incomplete"}).json()
    assert listing["total"] == 2


def test_chunks_are_validated(services):
    take = services.recordings.start("A", 3)
    bad = _stream(100, 3)
    bad["wrench"] = bad["wrench"][:, :5]
    with pytest.raises(Invalid, match="wrench"):
        services.recordings.append_chunk(take.id, bad)
    bad = _stream(100, 3)
    bad["wrench"][5, 0] = np.nan
    with pytest.raises(Invalid, match="wrench"):
        services.recordings.append_chunk(take.id, bad)
    with pytest.raises(Invalid, match="case"):
        services.recordings.start("A", 19)
    with pytest.raises(Conflict):
        services.recordings.finish(take.id)  # no data yet


def test_discard_removes_row_samples_and_files(services, client):
    take = services.recordings.start("A", 5)
    services.recordings.append_chunk(take.id, _stream(1000, 5))
    services.recordings.finish(take.id)
    path = services.store.path_of(services.recordings.trace_artifact(take.id))
    assert path.exists()
    assert client.delete(f"/api/recordings/{take.id}").status_code == 204
    assert not path.exists()
    assert client.get(f"/api/recordings/{take.id}").status_code == 404
    assert client.delete(f"/api/recordings/{take.id}").status_code == 404


def test_recording_job_requests_are_validated(client):
    for body, field in (
        ({"line": "nope"}, "line"),
        ({"line": "A", "cases": [0]}, "body.cases"),
        ({"line": "A", "cases": [1] * 19}, "body.cases"),
        ({"line": "A", "seed": -1}, "body.seed"),
    ):
        response = client.post("/api/recordings", json=body)
        assert response.status_code == 422, response.text
        assert response.json()["field"].startswith(field), response.json()
    assert client.get("/api/jobs").json()["total"] == 0


@pytest.mark.slow
def test_scripted_recording_job_stores_complete_takes(services, client):
    """Two real scripted cases on the simulated cell (tens of seconds on a loaded machine)."""
    from tests.server.api_support import wait_http_job

    response = client.post("/api/recordings", json={"line": "A", "cases": [1, 7], "seed": 0, "build_dataset": True})
    assert response.status_code == 202, response.text
    job = wait_http_job(client, response.json()["id"], timeout_s=300)
    assert job["state"] == "succeeded", job
    ids = job["result"]["recording_ids"]
    takes = [client.get(f"/api/recordings/{rid}").json() for rid in ids]
    assert [t["case"] for t in takes] == [1, 7] and all(t["status"] == "complete" for t in takes)
    assert all(t["n_samples"] == 300 and t["operator"] == "scripted" and t["has_trace"] for t in takes)
    dataset = services.datasets.load(job["result"]["dataset_id"])
    assert len(dataset) == 600 and sorted(set(dataset.y.tolist())) == [1, 7]


def test_finish_takes_samples_windowed_by_the_caller(services):
    take = services.recordings.start("A", 7)
    services.recordings.append_chunk(take.id, _stream(1000, 7))
    X = np.arange(10.0).reshape(2, 5)
    done = services.recordings.finish(
        take.id,
        samples={"X": X, "time_s": np.array([0.4, 0.9]), "flagged": np.array([True, False])},
        audit_reasons=["ramp", ""],
    )
    assert done.n_samples == 2 and done.n_flagged == 1 and done.meta["audit_reasons"] == ["ramp"]
    assert np.array_equal(services.recordings.samples(take.id)["X"], X)


def _finished_take(services, line: str, case: int, *, awaiting_review: bool) -> str:
    take = services.recordings.start(line, case, awaiting_review=awaiting_review)
    services.recordings.append_chunk(take.id, _stream(2000, case))
    return services.recordings.finish(take.id).id


def test_a_take_awaiting_review_counts_only_once_kept_and_keep_replaces_atomically(services):
    first = _finished_take(services, "A", 7, awaiting_review=True)
    assert 7 not in services.recordings.kept("A")  # a reload or restart now does not resume an unkept take
    services.recordings.keep(first)
    assert services.recordings.kept("A")[7].id == first

    second = _finished_take(services, "A", 7, awaiting_review=True)
    assert services.recordings.kept("A")[7].id == first  # the newer take is not the case's until kept
    services.recordings.keep(second, replacing=first)
    assert services.recordings.kept("A")[7].id == second
    assert all(r.id != first for r in services.recordings.list(limit=500).items)


def test_keep_refuses_a_replacement_of_another_case_and_changes_nothing(services):
    other = _finished_take(services, "A", 3, awaiting_review=False)
    take = _finished_take(services, "A", 7, awaiting_review=True)
    with pytest.raises(Conflict) as error:
        services.recordings.keep(take, replacing=other)
    assert error.value.field == "replacing" and "case 7" in (error.value.allowed or "")
    assert services.recordings.kept("A")[3].id == other and 7 not in services.recordings.kept("A")
    open_take = services.recordings.start("A", 5)
    with pytest.raises(Conflict) as error:
        services.recordings.keep(open_take.id)
    assert error.value.field == "recording_id"

"""The study job (server/services/study_job.py) through the services: a tiny study runs to its report on
the thread executor; an attempt that dies resumes from the study's folder; bad requests are refused naming
their field; cancellation stops it; every job kind is registered."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from server.db.migrate import upgrade
from server.errors import Conflict, Invalid, NotFound
from server.jobs import JobState, ThreadExecutor
from server.services import Services
from server.services.jobs import JOB_KINDS
from server.services.study_job import make_study_job
from server.workflows.study import MAX_INSERTIONS, MODEL_KINDS
from sim.contact_state import N_CLASSES
from tests.server.api_support import SHORT_LINE, TINY_PROTOCOL, wait_job
from tests.wait import wait_until

pytestmark = pytest.mark.slow


def tiny_options(**overrides: Any) -> dict[str, Any]:
    return {"targets": [SHORT_LINE], "conditions": [1], "seeds": 1, "protocol": TINY_PROTOCOL, **overrides}


def start_tiny(services: Services, **overrides: Any):
    return services.studies.start(SHORT_LINE, **tiny_options(**overrides))


class CountingExecutor(ThreadExecutor):
    """A thread executor that counts the tasks it is given, per fan-out."""

    def __init__(self) -> None:
        super().__init__(max_workers=2)
        self.fanouts: list[int] = []

    def map(self, fn, tasks, **kwargs) -> Iterator[tuple[str, Any]]:
        self.fanouts.append(len(tasks))
        return super().map(fn, tasks, **kwargs)


class StubContext:
    """The parts of a JobContext the study job uses, for re-running a job's attempt by hand."""

    def __init__(self, job_id: str, attempt: int, executor: ThreadExecutor) -> None:
        self.job_id, self.attempt, self.executor = job_id, attempt, executor
        self.cancelled = False
        self.fractions: list[float] = []

    def check_cancelled(self) -> None:
        pass

    def progress(self, fraction: float, message: str | None = None, *, force: bool = False) -> None:
        self.fractions.append(fraction)


def test_a_study_job_interrupted_at_its_insertions_resumes_from_its_folder(services: Services):
    params = services.studies.job_params(SHORT_LINE, **tiny_options())
    job = make_study_job(services.studies.study_dir)

    class DiesAtInsertions(CountingExecutor):
        def map(self, fn, tasks, **kwargs):
            if self.fanouts:  # the second fan-out is the insertions: the server process dies here
                raise KeyboardInterrupt
            return super().map(fn, tasks, **kwargs)

    attempts = [DiesAtInsertions(), CountingExecutor(), CountingExecutor()]
    try:
        with pytest.raises(KeyboardInterrupt):
            job(StubContext("stdy-1", 1, attempts[0]), **params)
        # The reconciler re-runs a lost study job under the same id, so in the same folder.
        context = StubContext("stdy-1", 2, attempts[1])
        result = job(context, **params)
        again = job(StubContext("stdy-1", 3, attempts[2]), **params)
    finally:
        for executor in attempts:
            executor.close()
    assert attempts[0].fanouts == [2 * N_CLASSES]  # the source's probe and the target's own
    assert attempts[1].fanouts == [0, 1]  # probes from the folder, only the insertions (one start, 4 models)
    assert attempts[2].fanouts == [0, 0]
    assert context.fractions[-1] == 1.0 and context.fractions == sorted(context.fractions)

    report = result["report"]
    assert again["report"]["cells"] == report["cells"]
    assert [t["name"] for t in report["targets"]] == ["short"]
    assert sorted(c["model"] for c in report["cells"]) == sorted(MODEL_KINDS)
    assert all(c["target"] == "short" and c["n"] == 1 and c["condition"] == "1" for c in report["cells"])
    assert set(report["accuracy"]["short"]) == set(MODEL_KINDS)
    assert "| short | 1.00 |" in result["markdown"]
    assert "figures" not in report  # no server paths in the result
    folder = services.studies.study_dir("stdy-1")
    assert (folder / "cache" / "cells.jsonl").is_file() and (folder / "study.png").is_file()


def test_cancelling_a_running_study_stops_it(services: Services):
    job = start_tiny(services)
    running = wait_until(
        lambda: services.jobs.get(job.id).state == JobState.RUNNING or None, timeout_s=60, what="the study to run"
    )
    assert running
    services.jobs.cancel(job.id)
    ended = wait_job(services, job.id, timeout_s=60)
    assert ended.state == JobState.CANCELLED
    assert ended.result is None
    with pytest.raises(Conflict):
        services.studies.heatmap_png(job.id)


@pytest.mark.parametrize(
    "field, overrides",
    [
        ("targets", {"targets": [SHORT_LINE, {**SHORT_LINE, "friction": 0.5}]}),
        ("targets[0]", {"targets": ["no-such-line"]}),
        ("seeds", {"seeds": 0}),
        ("seeds", {"seeds": 101}),
        ("probe_seed", {"probe_seed": -1}),
        ("conditions", {"conditions": [1, 1]}),
        ("conditions[0]", {"conditions": [4]}),
        ("protocol.duration_s", {"protocol": {"duration_s": 0.0}}),
        ("protocol.pace", {"protocol": {"pace": 1.0}}),
    ],
)
def test_bad_study_requests_name_their_field_and_queue_nothing(services: Services, field, overrides):
    with pytest.raises(Invalid) as caught:
        start_tiny(services, **overrides)
    assert caught.value.field == field and caught.value.allowed
    assert services.jobs.list(kind="study") == []


def test_a_study_over_the_insertion_limit_is_refused_naming_seeds(services: Services):
    # Every built-in target × 4 models × 3 conditions × 100 seeds is over the limit.
    with pytest.raises(Invalid) as caught:
        services.studies.start("A", seeds=100)
    assert caught.value.field == "seeds" and str(MAX_INSERTIONS) in caught.value.allowed
    assert services.jobs.list(kind="study") == []


def test_every_job_kind_is_registered(services: Services):
    assert services.jobs.kinds == sorted(JOB_KINDS)


def test_a_job_of_another_kind_is_no_study(services: Services):
    with pytest.raises(NotFound) as caught:
        services.studies.get(services.jobs.submit("run", {"run_id": "missing"}).id)
    assert caught.value.field == "study_id"


def test_a_study_interrupted_by_a_server_shutdown_resumes_on_the_next_start(settings):
    first = Services(settings)
    upgrade(first.db.engine)
    first.start()
    try:
        job = start_tiny(first, seeds=3)
        wait_until(
            lambda: first.jobs.get(job.id).message.startswith("insert") or first.jobs.get(job.id).terminal,
            timeout_s=120,
            what="the study to reach its insertions",
        )
    finally:
        first.close()  # the server stops while the insertions run
    assert first.jobs.get(job.id).state == JobState.QUEUED  # idempotent: requeued, not failed

    executor = CountingExecutor()
    second = Services(settings, executor=executor)
    second.start()
    try:
        ended = wait_job(second, job.id, timeout_s=120)
    finally:
        second.close()
    assert ended.state == JobState.SUCCEEDED, ended.error
    assert ended.attempts == 2
    assert executor.fanouts[0] == 0  # both probes came from the study's folder
    assert executor.fanouts[1] <= 3  # at most one task per start (seed), each running the 4 models
    assert all(c["n"] == 3 for c in ended.result["report"]["cells"])

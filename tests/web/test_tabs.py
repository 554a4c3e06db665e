"""Tab logic of a running studio over real Services: probe take → storage, autonomous run, training, landing.

Tests wait on the futures the tabs expose (``take_done``, ``run_done``, ``training_done``,
``generation_done``), never on status text.
"""

from __future__ import annotations

import numpy as np

from server.api.landing import render_landing
from sim.contact_state import N_CLASSES as N_CASES
from tests.wait import wait_until
from tests.web.support import store_model, synthetic_dataset
from web.train_tab import confusion_html


def test_probe_take_is_stored_complete_and_kept_cases_count(studio, services):
    probe = studio.probe
    take = probe.start_take(15)
    probe.operator.set_axis("x", 1)
    probe.take_done.result(timeout=60)
    assert take.phase == "done", take.error
    case, recording_id, result = probe.pending_review
    stored = services.recordings.get(recording_id)
    assert stored.status == "complete" and stored.case == 15 and stored.operator == "human"
    assert stored.n_samples == len(result.features) == probe.protocol.samples_per_case
    samples = services.recordings.samples(recording_id)
    assert np.allclose(samples["X"], result.features)
    tab = studio.autonomous
    tab.refresh()
    trace = tab.load_replay(f"recording {recording_id}")
    assert len(trace["time_s"]) == result.n_steps
    tab.show_replay_time(float(trace["time_s"][-1]))
    assert "tip (" in tab.replay_text.content
    probe.review("Keep")
    assert probe.slots[15].status in ("recorded", "flagged") and probe.kept == 1
    assert "1/18" in probe.progress.content
    assert probe.build_button.disabled, "Build dataset waits for all 18 cases"


def test_discarded_take_is_deleted(studio, services):
    probe = studio.probe
    take = probe.start_take(3)
    probe.take_done.result(timeout=60)
    assert take.phase == "done", take.error
    recording_id = probe.pending_review[1]
    probe.review("Discard")
    assert services.recordings.list(limit=10).total == 0, recording_id
    assert probe.kept == 0


def test_closing_mid_take_leaves_the_recording_incomplete(services):
    from web.studio import Studio

    studio = Studio(services, port=0, take_duration_s=60.0, countdown_s=0.0).start()
    try:
        take = studio.probe.start_take(9)
        wait_until(lambda: take.sink.recording_id is not None, timeout_s=60, what="the first chunk")
        studio.context.control.lock.take(7)
        studio.context.control.lock.drop_client(7)  # the operator's browser disconnects
        studio.probe.take_done.result(timeout=30)
        assert take.phase == "incomplete"
    finally:
        studio.stop()
    assert services.recordings.get(take.sink.recording_id).status == "incomplete"


def test_autonomous_run_shows_a_banner_and_is_stored(studio, services):
    model_id = store_model(services)
    tab = studio.autonomous
    tab.refresh()
    tab.speed_dropdown.value = "as fast as possible"
    task = tab.start_run(model_id=model_id, max_time_s=2.0)
    tab.run_done.result(timeout=120)
    assert task.error is None and task.result is not None
    assert tab.last_run_id is not None, tab.banner.content
    run = services.runs.get(tab.last_run_id)
    assert run.mode == "live" and run.event == task.result.event and run.model_id == model_id
    assert ("INSERTED" if task.result.success else task.result.event.upper()) in tab.banner.content
    trace = tab.load_replay(f"run {run.id}")
    tab.show_replay_time(float(trace["time_s"][len(trace["time_s"]) // 2]))
    assert "depth" in tab.replay_text.content and not tab.scrubber.disabled


def test_training_job_from_the_tab_reports_accuracy_and_confusion(studio, services):
    dataset_id = services.datasets.store(synthetic_dataset(), origin="upload", name="synthetic").id
    tab = studio.train
    tab.refresh()
    tab.epochs.value = 10
    tab.start_training([dataset_id])
    model_id = tab.training_done.result(timeout=120)
    assert tab.model_id == model_id and services.models.get(model_id).origin == "training"
    assert "accuracy" in tab.train_status.content and tab.train_progress.value == 100.0
    assert tab.confusion.content.count("<tr>") == N_CASES + 1


def test_confusion_table_shades_rows_by_share():
    matrix = np.zeros((18, 18))
    matrix[0, 0], matrix[0, 1] = 9, 1
    page = confusion_html(matrix)
    assert "rgb(75,75,255)" in page  # 90 % on the diagonal
    assert "rgb(255,235,235)" in page  # 10 % off the diagonal


def test_landing_links_studio_docs_and_escapes_names(services):
    services.datasets.store(synthetic_dataset(), origin="upload", name="<script>x</script>")
    page = render_landing(services)
    assert "/docs" in page and f":{services.settings.studio_port}/" in page
    assert "&lt;script&gt;" in page and "<script>" not in page


def test_generation_job_from_the_tab_stores_virtual_data_and_shows_membership_functions(studio, services):
    source = services.datasets.store(synthetic_dataset(per_class=20), origin="upload", name="measured A").id
    tab = studio.train
    tab.refresh()
    tab.n_samples.value = 180
    tab.start_generation(source, "B")
    dataset_id = tab.generation_done.result(timeout=120)
    assert tab.generated_dataset_id == dataset_id
    generated = services.datasets.get(dataset_id)
    assert generated.n_virtual == 180 and generated.origin == "generation"
    assert "data:image/png;base64," in tab.membership.content

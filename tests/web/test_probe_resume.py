"""The probe tab keeps the operator's work: resume from storage, confirmed replace, scripted fill, gating.

Over real Services on a temporary SQLite and a running studio (``tests/web/conftest.py``); waits use the
tab's futures (``take_done``, ``fill_done``).
"""

from __future__ import annotations

import pytest
from viser import _messages

from server.errors import NotFound
from sim.contact_state import N_CLASSES as N_CASES
from tests.wait import wait_until
from tests.web.raw_client import RawClient
from web.gui_gate import GuiGate


def record_and_keep(probe, case: int, *, axis: str = "x", sign: int = 1) -> str:
    """One hand take of ``case`` kept; returns its recording id."""
    take = probe.start_take(case)
    probe.operator.set_axis(axis, sign)
    probe.take_done.result(timeout=60)
    assert take.phase == "done", take.error
    recording_id = probe.pending_review[1]
    probe.review("Keep", replace_confirmed=True)
    return recording_id


def test_kept_query_lists_the_newest_complete_take_per_case_of_a_line_and_protocol(studio, services):
    probe = studio.probe
    first = record_and_keep(probe, 15)
    take = probe.start_take(4)
    probe.take_done.result(timeout=60)
    pending = probe.pending_review[1]  # complete in storage, still under review
    probe.review("Discard")
    kept = services.recordings.kept("A", protocol=probe.protocol.to_dict())
    assert {case: row.id for case, row in kept.items()} == {15: first}, take.error
    assert services.recordings.kept("B") == {}
    other = {**probe.protocol.to_dict(), "duration_s": 20.0}
    assert services.recordings.kept("A", protocol=other) == {}, "a take of another protocol is not resumed"
    with pytest.raises(NotFound):
        services.recordings.get(pending)


def test_switching_line_and_back_or_restarting_resumes_the_kept_takes(studio, services):
    from web.studio import Studio

    probe = studio.probe
    recording_id = record_and_keep(probe, 15)
    probe.load_line("B")
    assert probe.kept == 0 and "0/18" in probe.progress.content
    probe.load_line("A")
    assert probe.kept == 1 and probe.slots[15].recording_id == recording_id
    assert probe.slots[15].operator == "human" and "| human |" in probe.case_table.content
    assert "1/18" in probe.progress.content
    studio.stop()
    again = Studio(services, host="127.0.0.1", port=0, take_duration_s=1.0, countdown_s=0.2).start()
    try:
        assert again.probe.slots[15].recording_id == recording_id, "a restart resumes from storage"
    finally:
        again.stop()


def test_replacing_a_kept_take_needs_a_confirmation_and_then_deletes_the_old_one(studio, services):
    probe = studio.probe
    old = record_and_keep(probe, 3, axis="z", sign=1)
    take = probe.start_take(3)
    probe.take_done.result(timeout=60)
    assert take.phase == "done", take.error
    new = probe.pending_review[1]
    with pytest.raises(RuntimeError, match="confirm replacing"):
        probe.review("Keep")
    assert services.recordings.get(old).status == "complete", "nothing is deleted unconfirmed"
    assert probe.pending_review is not None and probe.slots[3].recording_id == old
    probe.review("Keep", replace_confirmed=True)
    assert probe.slots[3].recording_id == new
    with pytest.raises(NotFound):
        services.recordings.get(old)


def test_scripted_fill_completes_the_probe_and_the_dataset_names_who_pushed(studio, services):
    probe = studio.probe
    human = record_and_keep(probe, 15)
    eta_before = probe.time_left_s()
    (case_s,) = probe.case_times_s  # the hand's case, re-seats and settling included
    assert case_s >= probe.protocol.duration_s + probe.protocol.settle_s
    assert eta_before == pytest.approx((N_CASES - 1) * (studio.context.countdown_s + case_s))
    minutes, seconds = divmod(round(eta_before), 60)
    assert f"about {minutes} min {seconds:02d} s left" in probe.progress.content
    fill = probe.fill_scripted()
    assert probe.take_running and probe.scripted_button.disabled
    probe.fill_done.result(timeout=600)
    assert fill.done_cases == [k for k in range(1, N_CASES + 1) if k != 15]
    assert probe.kept == N_CASES and probe.time_left_s() == 0.0 and not probe.build_button.disabled
    assert {probe.slots[k].operator for k in fill.done_cases} == {"scripted"}
    for k in fill.done_cases:
        assert services.recordings.get(probe.slots[k].recording_id).operator == "scripted"
    # the fill's takes are kept in storage too: a reload or restart resumes all 18
    kept = services.recordings.kept(probe.line.name, protocol=probe.protocol.to_dict())
    assert {k: r.id for k, r in kept.items()} == {k: probe.slots[k].recording_id for k in range(1, N_CASES + 1)}
    dataset_id = probe.build_dataset()
    row = services.datasets.get(dataset_id)
    operators = services.datasets.load(dataset_id).meta["operators"]
    assert operators[human] == "human" and sorted(set(operators.values())) == ["human", "scripted"]
    flagged = sum(slot.n_flagged for slot in probe.slots.values())
    assert dataset_id in probe.dataset_text.content and f"flags {flagged}" in probe.dataset_text.content
    assert f"{row.n_samples} samples" in probe.dataset_text.content


def test_load_line_refuses_while_a_take_awaits_review(studio):
    probe = studio.probe
    probe.start_take(9)
    probe.take_done.result(timeout=60)
    with pytest.raises(RuntimeError, match="keep or discard"):
        probe.load_line("B")
    probe.review("Discard")


def test_new_probe_controls_answer_to_the_holder_only(studio):
    probe = studio.probe
    gate: GuiGate = studio.gate
    for handle, value in ((probe.x_slider, 1.0), (probe.z_slider, -1.0), (probe.frame_button, True)):
        update = _messages.GuiUpdateMessage(uuid=handle._impl.uuid, updates={"value": value})
        assert gate.decide(12345, update) is None, f"a watcher moved {handle.label}"
    studio.context.control.lock.take(12345)
    try:
        update = _messages.GuiUpdateMessage(uuid=probe.x_slider._impl.uuid, updates={"value": 1.0})
        assert gate.decide(12345, update) is not None
        too_far = _messages.GuiUpdateMessage(uuid=probe.x_slider._impl.uuid, updates={"value": 9.0})
        assert gate.decide(12345, too_far) is None, "the slider's travel is the case's push amplitude"
    finally:
        studio.context.control.lock.release(12345)


def test_a_watchers_slider_move_does_not_push_the_line(studio):
    probe = studio.probe
    port = studio.server.get_port()
    with RawClient(port, origin=f"http://127.0.0.1:{port}") as client:
        client.announce()
        wait_until(studio.server.get_clients, timeout_s=30, what="the watcher to register")
        client.update(probe.x_slider, value=2.0)
        client.update(studio.train.mf_label, value=9)  # a watcher-usable control: proves the first was seen
        wait_until(lambda: studio.train.mf_label.value == 9, timeout_s=30, what="the sentinel update")
    assert probe.operator.target_mm == (0.0, 0.0) and probe.x_slider.value == 0.0

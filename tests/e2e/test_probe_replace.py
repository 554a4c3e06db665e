"""Replacing a kept probe take, confirmed in the browser: cancel keeps the old recording, confirm replaces it.

One browser takes control, records case 5 and keeps it with the Y key; it picks case 5 again, records it
and presses Y: the studio asks, in a dialog naming the kept recording, before it deletes that take. The
real mouse first clicks "Cancel": the old recording is still the case's (in the panel and in storage,
read through Services) and the new take still awaits review. Y again, and the mouse clicks "Delete the
old take and keep the new one": only then is the old recording gone and the new one the case's.
"""

from __future__ import annotations

from typing import Any

import pytest

from server.errors import NotFound
from tests.e2e.conftest import shot
from tests.e2e.test_operator_gizmo import choose_case
from tests.e2e.test_operator_probe import take_control
from tests.wait import wait_until

pytestmark = [pytest.mark.e2e, pytest.mark.slow]
CASE = 5
REVIEW_TEXT = "Keep, discard or re-record?"
CONFIRM = "Delete the old take and keep the new one"
CANCEL = "Cancel (nothing is deleted)"


def record_case(page: Any, probe: Any) -> str:
    """Click "Record case" and wait for the take's review; returns the new take's recording id."""
    page.get_by_role("button", name="Record case").click()
    wait_until(lambda: probe.pending_review is not None, timeout_s=90, what="the take to await review")
    page.get_by_text(REVIEW_TEXT).wait_for(timeout=30_000)
    case, recording_id, _ = probe.pending_review
    assert case == CASE
    return str(recording_id)


def click(page: Any, name: str) -> None:
    """Move the real mouse onto the button named ``name`` and click it there."""
    button = page.get_by_role("button", name=name, exact=True)
    button.wait_for(timeout=30_000)
    box = button.bounding_box()
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


def test_replacing_a_kept_take_asks_and_deletes_the_old_recording_only_when_confirmed(
    open_studio: Any, stack: dict[str, Any]
) -> None:
    studio, services = stack["studio"], stack["services"]
    probe = studio.probe
    page = open_studio()
    take_control(page)
    choose_case(page, probe, CASE)

    old = record_case(page, probe)
    page.keyboard.press("y")
    wait_until(lambda: probe.slots[CASE].recording_id == old, timeout_s=30, what=f"case {CASE} kept")
    assert probe.pending_review is None

    # The same case again: Y asks before the kept take is deleted, naming it.
    choose_case(page, probe, CASE)
    new = record_case(page, probe)
    assert new != old
    page.keyboard.press("y")
    dialog = page.get_by_role("dialog")
    dialog.get_by_text(f"Replace the kept take of case {CASE}?").wait_for(timeout=30_000)
    shot(page, "probe_replace_confirm")
    dialog.get_by_text(old).wait_for(timeout=30_000)
    assert probe.slots[CASE].recording_id == old and services.recordings.get(old).status == "complete"

    # Cancel: nothing is deleted, the old take is still the case's, the new one still awaits review.
    click(page, CANCEL)
    dialog.wait_for(state="detached", timeout=30_000)
    assert probe.slots[CASE].recording_id == old, "cancel replaced the kept take"
    assert services.recordings.get(old).status == "complete", "cancel deleted the kept take"
    assert probe.pending_review is not None and probe.pending_review[1] == new, "the new take left review"
    assert services.recordings.get(new).status == "complete"
    page.get_by_text(REVIEW_TEXT).wait_for(timeout=30_000)

    # Y again, and confirm: the new take is the case's, the old one is gone from storage.
    page.keyboard.press("y")
    dialog.get_by_text(f"Replace the kept take of case {CASE}?").wait_for(timeout=30_000)
    assert services.recordings.get(old).status == "complete", "deleted before the confirmation"
    click(page, CONFIRM)
    wait_until(lambda: probe.slots[CASE].recording_id == new, timeout_s=30, what="the new take kept")
    dialog.wait_for(state="detached", timeout=30_000)
    page.get_by_text(f"Case {CASE} kept").first.wait_for(timeout=30_000)
    assert probe.pending_review is None
    with pytest.raises(NotFound):
        services.recordings.get(old)
    kept = services.recordings.kept(probe.line.name, protocol=probe.protocol.to_dict())
    assert kept[CASE].id == new and services.recordings.get(new).status == "complete"
    page.get_by_text("Progress 1/18").first.wait_for(timeout=30_000)


def test_after_a_cancelled_replace_storage_still_names_the_kept_take_as_the_cases(stack: dict[str, Any]) -> None:
    """The storage side of the cancel above, without a browser: what a restart would resume."""
    services, studio = stack["services"], stack["studio"]
    probe = studio.probe
    case = CASE + 1
    # The previous test's page closes as this one starts; its control release would stop a take begun before.
    wait_until(lambda: studio.context.control.lock.holder is None, timeout_s=30, what="the last browser to let go")
    takes = []
    for _ in range(2):
        take = probe.start_take(case)
        probe.take_done.result(timeout=120)
        assert take.phase == "done" and probe.pending_review is not None, (take.phase, take.error)
        takes.append(probe.pending_review[1])
        if len(takes) == 1:
            probe.review("Keep")
    old, new = takes
    with pytest.raises(RuntimeError, match="confirm replacing"):
        probe.review("Keep")  # no browser to confirm in: the same as a cancel
    try:
        assert probe.slots[case].recording_id == old
        kept = services.recordings.kept(probe.line.name, protocol=probe.protocol.to_dict())
        assert kept[case].id == old, "storage resumes the unconfirmed take"
    finally:
        probe.review("Discard")

"""An operator's probe in a real browser: keys that never fly the camera, sliders, resume, scripted fill.

One browser takes control, frames the contact, records two cases with the keyboard (push keys J/L/I/K,
Y keeps) and one with the offset sliders, checks through viser's client state that the camera never
moved, reloads the page and switches line and back (the kept cases are still there), fills the rest with
the scripted operator and builds the dataset (its id is shown).
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from tests.e2e.conftest import shot
from tests.wait import wait_until
from web.camera import CONTACT_POSITION_M

pytestmark = [pytest.mark.e2e, pytest.mark.slow]
DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "studio_probe.png"


def take_control(page) -> None:
    page.get_by_role("button", name="Take control").click()
    page.get_by_text("You operate the cell.").wait_for(timeout=30_000)


def camera_pose(studio) -> np.ndarray:
    """Position and look-at of the operator's browser camera, as that browser last reported it."""
    client = studio.server.get_clients()[studio.context.control.lock.holder]
    return np.concatenate([client.camera.position, client.camera.look_at])


def wait_camera_still(studio, *, near: tuple[float, float, float] | None = None) -> np.ndarray:
    """The pose once two reads 0.3 s apart agree (and it is ``near`` the given position, when given)."""
    last = [camera_pose(studio)]

    def still() -> bool:
        time.sleep(0.3)
        pose = camera_pose(studio)
        steady = np.allclose(pose, last[0], atol=1e-6) and (near is None or np.allclose(pose[:3], near, atol=1e-3))
        last[0] = pose
        return bool(steady)

    wait_until(still, timeout_s=30, what="the camera to settle")
    return last[0]


def record_with_keys(page, studio, case: int, presses: list[str], direction: tuple[int, int]) -> None:
    probe = studio.probe
    assert probe.selected_case == case
    # Pushes set before Record carry into the take (a loaded machine can delay a key past a 1.5 s take).
    for key in presses:
        page.keyboard.down(key)
    page.wait_for_timeout(400)  # held like a hand would: viser must not fly the camera meanwhile
    for key in presses:
        page.keyboard.up(key)
    wait_until(lambda: probe.operator.direction == direction, timeout_s=30, what="the push keys")
    page.get_by_role("button", name="Record case").click()
    page.get_by_text("push x: −").first.wait_for(timeout=30_000)
    page.get_by_text("Keep, discard or re-record?").wait_for(timeout=90_000)
    page.keyboard.press("y")
    wait_until(lambda: probe.slots[case].status != "pending", timeout_s=30, what=f"case {case} kept")


def set_offset(page, slider, value_mm: float) -> None:
    """Type into the number box beside a viser slider (the control's DOM id is its uuid)."""
    box = page.locator(f'[id="{slider._impl.uuid}"]').locator("xpath=following-sibling::*[1]//input")
    box.fill(f"{value_mm:g}")
    box.press("Tab")


def choose_line(page, studio, name: str) -> None:
    page.locator(f'[id="{studio.probe.line_dropdown._impl.uuid}"]').click()
    page.get_by_role("option", name=name, exact=True).click()
    wait_until(lambda: studio.probe.line_dropdown.value == name, timeout_s=30, what=f"line {name} chosen")
    page.get_by_role("button", name="Load line (reset cell)").click()


def test_operator_probe_keeps_its_work_and_never_flies_the_camera(open_studio, stack):
    studio = stack["studio"]
    probe = studio.probe
    page = open_studio()
    take_control(page)
    page.get_by_role("button", name="Frame the contact").click()
    framed = wait_camera_still(studio, near=CONTACT_POSITION_M)

    # Case 1 (push −x, push −z) and case 2 (push −x, push −z, other roll) with the push keys, kept with Y.
    record_with_keys(page, studio, 1, ["j", "k"], (-1, -1))
    record_with_keys(page, studio, 2, ["j", "k"], (-1, -1))
    assert np.allclose(wait_camera_still(studio), framed, atol=1e-6), "the probe keys moved the camera"
    for case in (1, 2):
        stored = stack["services"].recordings.get(probe.slots[case].recording_id)
        offsets = stack["services"].recordings.trace(stored.id)["line_offset_m"]
        assert stored.operator == "human" and offsets[:, [0, 2]].max() <= 0.0, "J and K push −x, −z only"
        assert offsets[:, 0].min() < -1e-3 and offsets[:, 2].min() < -1e-3, "J and K pushed −x, −z"

    # Case 3 with the sliders: the recorded command is the operator's analog offset.
    assert probe.selected_case == 3
    spec = probe.protocol.case(3)
    set_offset(page, probe.x_slider, 2.5 * spec.dx)  # set before Record: the push carries into the take
    set_offset(page, probe.z_slider, 2.5 * spec.dz)
    page.evaluate("document.activeElement && document.activeElement.blur()")
    wait_until(lambda: probe.operator.target_mm == (2.5 * spec.dx, 2.5 * spec.dz), timeout_s=30, what="the sliders")
    before = probe.take
    page.get_by_role("button", name="Record case").click()
    wait_until(  # the click reaches the studio a moment later: the previous take must not count
        lambda: probe.take is not None and probe.take is not before and probe.take.phase != "countdown",
        timeout_s=30,
        what="the recording to start",
    )
    # The page shows the recording (or, on a loaded machine, already its review): the picture is taken then.
    recording = page.get_by_text("Recording case 3").or_(page.get_by_text("Keep, discard or re-record?"))
    recording.first.wait_for(timeout=30_000)
    path = shot(page, "probe_mid_take")
    if os.environ.get("LIVELINE_UPDATE_DOCS") == "1":  # refresh the docs picture only when asked
        shutil.copyfile(path, DOCS_SCREENSHOT)
    page.get_by_text("Keep, discard or re-record?").wait_for(timeout=90_000)
    page.get_by_role("button", name="Keep").click()
    wait_until(lambda: probe.slots[3].status != "pending", timeout_s=30, what="case 3 kept")
    trace = stack["services"].recordings.trace(probe.slots[3].recording_id)
    # The hand approaches the typed 2.5 mm from zero (first order), never beyond it; z was left at 0.
    x_mm = 1000 * trace["line_offset_m"][:, 0] * spec.dx
    assert spec.dz == 0 and not trace["line_offset_m"][:, 2].any(), "z was left at 0"
    assert 1.0 < x_mm.max() <= 2.5 + 1e-9 and x_mm.min() >= 0.0, "the sliders' offset is recorded"
    assert np.allclose(camera_pose(studio), framed, atol=1e-6)

    # A reload, then a line switch and back: the three kept cases come back from storage.
    page.reload()
    page.get_by_text("Take control").first.wait_for(timeout=60_000)
    take_control(page)
    page.get_by_text("Progress 3/18").first.wait_for(timeout=30_000)
    choose_line(page, studio, "B")
    page.get_by_text("Progress 0/18").first.wait_for(timeout=30_000)
    choose_line(page, studio, "A")
    page.get_by_text("Progress 3/18").first.wait_for(timeout=30_000)
    assert [probe.slots[k].operator for k in (1, 2, 3)] == ["human"] * 3

    # The scripted operator fills the rest; rows name who pushed; the dataset id stays visible.
    page.get_by_role("button", name="Record the remaining cases with the scripted operator").click()
    page.get_by_text("Progress 18/18").first.wait_for(timeout=120_000)
    assert page.get_by_text("scripted", exact=True).count() >= 15
    page.get_by_role("button", name="Build dataset").click()
    wait_until(lambda: probe.dataset_id, timeout_s=60, what="the dataset")
    page.get_by_text(probe.dataset_id).first.wait_for(timeout=30_000)
    page.get_by_text("training leaves them out").first.wait_for(timeout=30_000)
    shot(page, "probe_dataset_built")

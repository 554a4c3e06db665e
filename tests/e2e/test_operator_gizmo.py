"""A probe case recorded with the gizmo, dragged by the real mouse in Debian chromium.

The operator takes control and picks case 3 (push −x, hold z); each browser's camera is pointed at the
gizmo at the line clamp, and the mouse goes down on the gizmo's x arrow (its pixel projected from the
camera the browser reported), moves and goes up. A watcher's browser shows no gizmo: its drag there turns
its own view and pushes nothing. The operator's drag sets the target (the x slider follows), the case is
recorded with a second drag while it records, and the stored command approaches the first dragged
offset from zero, then goes back toward the second; the operator's camera never moves (the gizmo, not
the viewer, took the mouse).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from benchmarks.browser import aim_at_gizmo, drag_gizmo
from tests.e2e.conftest import shot
from tests.e2e.test_operator_probe import take_control
from tests.wait import wait_until

pytestmark = [pytest.mark.e2e, pytest.mark.slow]
CASE = 3
DRAG_MM = -2.0
#: The drag during the take, mm (back toward zero).
DRAG_BACK_MM = 1.0
#: Recorded seconds of the take (the paper's 20 s): room for a drag while it records, on a loaded machine.
TAKE_S = 20.0


def pose(client: Any) -> np.ndarray:
    """Position and look-at of a browser's camera, as that browser last reported it."""
    return np.concatenate([client.camera.position, client.camera.look_at])


def newest_client(studio: Any, known: set[int]) -> Any:
    new = wait_until(lambda: set(studio.server.get_clients()) - known, timeout_s=60, what="the browser to register")
    return studio.server.get_clients()[max(new)]


def choose_case(page: Any, probe: Any, case: int) -> None:
    page.locator(f'[id="{probe.case_dropdown._impl.uuid}"]').click()
    page.get_by_role("option", name=probe._case_option(case).strip()).click()
    wait_until(lambda: probe.selected_case == case, timeout_s=30, what=f"case {case} chosen")


def test_a_case_recorded_with_the_gizmo_follows_the_mouse(open_studio: Any, stack: dict[str, Any]) -> None:
    studio, services = stack["studio"], stack["services"]
    probe = studio.probe
    assert not probe.gizmo.visible, "nobody holds control yet"
    probe.set_take_duration(TAKE_S)

    page = open_studio()
    operator = newest_client(studio, set())
    take_control(page)
    choose_case(page, probe, CASE)
    assert probe.gizmo.visible and tuple(probe.gizmo.controls.active_axes) == (True, False, False)

    # A watcher's browser has no gizmo: the same drag where its arrow would be turns the watcher's own view.
    watcher_page = open_studio()
    watcher = newest_client(studio, {operator.client_id})
    wait_until(lambda: watcher.client_id in probe.gizmo.hidden_for, timeout_s=30, what="the gizmo hidden for a watcher")
    aim_at_gizmo(studio, watcher)
    shot(watcher_page, "gizmo_watcher_view")
    watcher_view = pose(watcher)
    drag_gizmo(studio, watcher, watcher_page, "x", 2 * DRAG_MM)
    wait_until(
        lambda: not np.allclose(pose(watcher), watcher_view, atol=1e-6), timeout_s=30, what="the watcher's view to turn"
    )
    assert probe.operator.target_mm == (0.0, 0.0) and probe.x_slider.value == 0.0, "a watcher pushed the line"
    watcher_page.close()

    # The operator drags the x arrow toward −x: the target and the slider follow the mouse.
    aim_at_gizmo(studio, operator)
    view = pose(operator)
    drag_gizmo(studio, operator, page, "x", DRAG_MM)
    wait_until(lambda: probe.operator.target_mm[0] < -0.5, timeout_s=30, what="the drag to set the target")
    target_x_mm, target_z_mm = probe.operator.target_mm
    assert target_z_mm == 0.0, "the case holds z"
    assert DRAG_MM * 1.5 <= target_x_mm <= DRAG_MM * 0.5, f"dragged {DRAG_MM} mm, target {target_x_mm} mm"
    wait_until(lambda: probe.x_slider.value == round(target_x_mm, 1), timeout_s=30, what="the slider to follow")
    shot(page, "gizmo_dragged")
    assert np.allclose(pose(operator), view, atol=1e-6), "the gizmo drag moved the camera"

    # Record with that push (it carries into the take); once the hand is near it, drag halfway back.
    before = probe.take
    page.get_by_role("button", name="Record case").click()
    wait_until(  # the click reaches the studio a moment later: wait for its new take
        lambda: (
            probe.take is not None
            and probe.take is not before
            and probe.take.phase == "recording"
            and probe.operator.offset_mm[0] < 0.8 * target_x_mm
        ),
        timeout_s=60,
        what="the recorded push to approach the dragged offset",
    )
    # Few mouse moves: while the cell records, a loaded machine's software WebGL takes seconds per move.
    drag_gizmo(studio, operator, page, "x", DRAG_BACK_MM, steps=2)
    wait_until(lambda: probe.operator.target_mm[0] > target_x_mm + 0.3, timeout_s=30, what="the mid-take drag")
    back_x_mm = probe.operator.target_mm[0]
    assert probe.take.phase == "recording", "the take must outlast the mid-take drag (take duration)"
    page.get_by_text("Keep, discard or re-record?").wait_for(timeout=120_000)
    page.keyboard.press("y")
    wait_until(lambda: probe.slots[CASE].status != "pending", timeout_s=30, what=f"case {CASE} kept")
    stored = services.recordings.get(probe.slots[CASE].recording_id)
    offsets_mm = 1000.0 * services.recordings.trace(stored.id)["line_offset_m"]
    assert stored.operator == "human"
    assert not offsets_mm[:, 2].any(), "z was held"
    x_mm = offsets_mm[:, 0]
    assert x_mm.max() <= 0.0 and x_mm.min() >= target_x_mm - 1e-9, "toward the drag only, never beyond it"
    assert x_mm.min() < 0.8 * target_x_mm, "the recorded command reached the first drag"
    assert back_x_mm - 0.05 <= x_mm[-1] <= 0.0, "after the mid-take drag the command went back toward it"
    assert np.allclose(pose(operator), view, atol=1e-6), "the camera moved during the take"
    assert probe.operator.target_mm == (0.0, 0.0) and tuple(probe.gizmo.controls.position) == (0.0, 0.0, 0.0), (
        "every take ends with the push, and the gizmo, back at zero"
    )

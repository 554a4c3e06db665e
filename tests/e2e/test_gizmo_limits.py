"""The probe gizmo dragged past its travel with the real mouse in Debian chromium.

Case 3 pushes −x and holds z; its travel is the protocol's push amplitude (± 3 mm). While the case
records, the operator's browser camera looks at the gizmo's x arrow from in front of the clamp (so the
line's advance toward the camera barely moves the arrow on screen) and the mouse drags that arrow 3x the
travel: every command the physics applies (the operator's commanded offsets, wrapped by the test) stays
within the travel, and a drag where the z arrow would be (z is held) commands nothing on z.

The page's own limit counts from where the drag began, while the gizmo's frame (clamp minus commanded
offset) moves with the clamp's lag during a push, so the page's gizmo can overshoot; and a page with wider
limits (an older or altered page) overshoots by millimetres. The server clips and sets the clipped
position, which should bring the page's gizmo (its three.js transform, read every animation frame) back.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from benchmarks.browser import aim_camera, drag_gizmo
from tests.e2e.conftest import shot
from tests.e2e.test_operator_gizmo import choose_case, newest_client, pose
from tests.e2e.test_operator_probe import take_control
from tests.wait import wait_until
from web.probe_gizmo import GIZMO_DRAWN_PER_COMMANDED, GIZMO_ROOT, GIZMO_SCALE_M, gizmo_limits_m

pytestmark = [pytest.mark.e2e, pytest.mark.slow]
CASE = 3
#: Recorded seconds of the take: longer than the drags on a loaded machine (the test stops it).
TAKE_S = 120.0
#: The camera looks at a point on the x arrow from this far in front of it (−y), m, with this field of view.
ARROW_DISTANCE_M = 0.45
ARROW_FOV_RAD = 0.25
#: Where the camera looks: this share of the arrow's length from the gizmo's centre.
AIM_SHARE = 0.6
#: Wider limits a page could have, m (the server's clip must hold anyway).
WIDE_LIMITS_M = ((-0.02 * GIZMO_DRAWN_PER_COMMANDED, 0.02 * GIZMO_DRAWN_PER_COMMANDED), (0.0, 0.0), (0.0, 0.0))
CONTROLS = f"{GIZMO_ROOT}/controls"
#: Tracks the page's gizmo transform (local translation, m) every animation frame: min, max and last.
TRACK_JS = """(name) => {
  const track = { min: [Infinity, Infinity, Infinity], max: [-Infinity, -Infinity, -Infinity], last: null };
  window.__gizmoTrack = track;
  const sample = () => {
    const node = window.__viserMutable && window.__viserMutable.nodeRefFromName[name];
    if (node) {
      const e = node.matrix.elements, p = [e[12], e[13], e[14]];
      for (let i = 0; i < 3; i++) { track.min[i] = Math.min(track.min[i], p[i]); track.max[i] = Math.max(track.max[i], p[i]); }
      track.last = p;
    }
    requestAnimationFrame(sample);
  };
  requestAnimationFrame(sample);
}"""
RESET_TRACK_JS = "() => { const t = window.__gizmoTrack; t.min = [Infinity, Infinity, Infinity]; t.max = [-Infinity, -Infinity, -Infinity]; }"


class CommandLog:
    """Wraps an operator's ``command``: keeps every line offset the physics is handed (m), thread-safe."""

    def __init__(self, operator: Any) -> None:
        self._command = operator.command
        self._lock = threading.Lock()
        self.offsets_m: list[tuple[float, float, float]] = []

    def __call__(self, take_time_s: float, observation: Any) -> Any:
        command = self._command(take_time_s, observation)
        with self._lock:
            self.offsets_m.append(tuple(command.line_offset_m))
        return command

    def array_mm(self) -> np.ndarray:
        with self._lock:
            return 1000.0 * np.array(self.offsets_m, dtype=float).reshape(-1, 3)


def aim_at_x_arrow(studio: Any, client: Any) -> None:
    """Point ``client``'s camera at the gizmo's x arrow from straight in front (−y) and wait for the browser
    to report that view."""
    centre = studio.probe.gizmo.origin_m + np.asarray(studio.probe.gizmo.controls.position, dtype=float)
    look_at = centre + np.array([AIM_SHARE * GIZMO_SCALE_M, 0.0, 0.0])
    aim_camera(client, look_at, look_at + np.array([0.0, -ARROW_DISTANCE_M, 0.0]), ARROW_FOV_RAD)


def page_track(page: Any) -> dict[str, Any]:
    track: dict[str, Any] = page.evaluate("() => window.__gizmoTrack")
    return track


def commanded_mm(drawn_m: float) -> float:
    """The commanded offset (mm) that a gizmo drawn at ``drawn_m`` (m) stands for."""
    return drawn_m * 1000.0 / GIZMO_DRAWN_PER_COMMANDED


def drag_x_arrow(studio: Any, client: Any, page: Any, offset_mm: float, phases: list[str], attempts: int = 3) -> None:
    """Grab the x arrow and drag it ``offset_mm`` of travel; re-aimed and tried again when the mouse went down
    beside the arrow (the line moves on screen during a take), at most ``attempts`` times."""
    for _ in range(attempts):
        aim_at_x_arrow(studio, client)
        seen = len(phases)
        drag_gizmo(studio, client, page, "x", offset_mm, steps=2)
        try:

            def ended(seen: int = seen) -> bool:
                return "end" in phases[seen:]

            wait_until(ended, timeout_s=15, what="the gizmo drag to end")
            return
        except AssertionError:
            continue
    raise AssertionError(f"the mouse never grabbed the x arrow in {attempts} attempts")


class PageKeptTheOvershoot(AssertionError):
    """The page's gizmo stayed past the travel after the server clipped the drag."""


def start_operating(open_studio: Any, studio: Any) -> tuple[Any, Any, list[str]]:
    """A page holding control with case 3 chosen, its gizmo tracked; returns (page, its client, drag phases)."""
    probe = studio.probe
    known = set(studio.server.get_clients())
    page = open_studio()
    client = newest_client(studio, known)
    take_control(page)
    choose_case(page, probe, CASE)
    assert tuple(probe.gizmo.controls.active_axes) == (True, False, False)
    page.evaluate(TRACK_JS, CONTROLS)
    phases: list[str] = []
    probe.gizmo.controls.on_update(lambda event: phases.append(event.phase))
    return page, client, phases


def test_a_drag_past_the_travel_commands_at_most_the_travel_and_nothing_on_z(
    open_studio: Any, stack: dict[str, Any]
) -> None:
    studio = stack["studio"]
    probe = studio.probe
    probe.set_take_duration(TAKE_S)
    limit_mm = probe.protocol.push_amplitude_mm
    spec = probe.protocol.case(CASE)
    assert spec.dx != 0 and spec.dz == 0, "the case pushes x and holds z"
    page, operator, phases = start_operating(open_studio, studio)
    commands = CommandLog(probe.operator)
    probe.operator.command = commands

    page.get_by_role("button", name="Record case").click()
    # the click reaches the studio's callback a moment later: until then there is no take
    wait_until(
        lambda: probe.take is not None and probe.take.phase == "recording", timeout_s=60, what="the take to record"
    )

    # 3x the travel toward −x: the target and the server's gizmo stop at the limit.
    drag_x_arrow(studio, operator, page, -3.0 * limit_mm, phases)
    wait_until(lambda: probe.operator.target_mm[0] <= -limit_mm + 0.05, timeout_s=30, what="the push at the limit")
    assert probe.operator.target_mm[0] >= -limit_mm - 1e-9
    assert probe.gizmo.controls.position[0] == pytest.approx(-limit_mm / 1000.0 * GIZMO_DRAWN_PER_COMMANDED, abs=1e-9)
    shot(page, "gizmo_at_limit")

    # Where the z arrow would be there is none: the drag turns the view and pushes nothing on z.
    view = pose(operator)
    drag_gizmo(studio, operator, page, "z", 3.0 * limit_mm, steps=2)
    wait_until(lambda: not np.allclose(pose(operator), view, atol=1e-6), timeout_s=30, what="the view to turn")
    assert probe.operator.target_mm[1] == 0.0 and probe.gizmo.controls.position[2] == 0.0

    assert probe.take.phase == "recording", "the take must outlast the drags (TAKE_S)"
    page.get_by_role("button", name="Stop take").click()
    wait_until(lambda: probe.take.phase == "incomplete", timeout_s=30, what="the take to stop")
    offsets_mm = commands.array_mm()
    assert len(offsets_mm) > 0
    assert np.abs(offsets_mm[:, 0]).max() <= limit_mm + 1e-9, f"commanded x reached {offsets_mm[:, 0].min()} mm"
    assert offsets_mm[:, 0].min() < -0.8 * limit_mm, "the drag pushed the line"
    assert not offsets_mm[:, 2].any(), "a command moved z, which the case holds"
    assert not offsets_mm[:, 1].any()


def test_a_page_that_overshoots_the_travel_snaps_back_to_the_clipped_position(
    open_studio: Any, stack: dict[str, Any]
) -> None:
    studio = stack["studio"]
    probe = studio.probe
    limit_mm = probe.protocol.push_amplitude_mm
    page, operator, phases = start_operating(open_studio, studio)
    probe.gizmo.controls.translation_limits = WIDE_LIMITS_M
    try:
        page.evaluate(RESET_TRACK_JS)
        drag_x_arrow(studio, operator, page, -2.0 * limit_mm, phases)
        assert commanded_mm(page_track(page)["min"][0]) < -limit_mm - 0.5, "the wider page did not overshoot"
        assert probe.operator.target_mm[0] == pytest.approx(-limit_mm, abs=1e-9), "the server clips the drag"
        try:
            wait_until(
                lambda: abs(commanded_mm(page_track(page)["last"][0]) + limit_mm) < 0.05,
                timeout_s=15,
                what="the page's gizmo to snap back to the clipped position",
            )
        except AssertionError as exc:
            raise PageKeptTheOvershoot(f"{exc}; the page shows {page_track(page)['last']} m") from exc
    finally:
        probe.gizmo.controls.translation_limits = gizmo_limits_m(probe.protocol.case(CASE), limit_mm)
        probe.set_offset_mm("x", 0.0)


def test_frame_the_gizmo_brings_the_arrow_into_view_with_a_drag_long_enough_to_aim(
    open_studio: Any, stack: dict[str, Any]
) -> None:
    """The default view frames the sleeve, where the clamp (and so the gizmo) is out of sight; one click on
    "Frame the gizmo" puts the x arrow on the canvas, 1 mm of commanded push at least 15 px of drag."""
    from benchmarks.browser import gizmo_arrow_px
    from web.camera import GIZMO_VIEW_OFFSET_M

    studio = stack["studio"]
    probe = studio.probe
    page, client, _ = start_operating(open_studio, studio)
    page.get_by_role("button", name="Frame the gizmo").click()
    expected = probe.gizmo.origin_m + np.array(GIZMO_VIEW_OFFSET_M)
    wait_until(
        lambda: np.allclose(client.camera.position, expected, atol=1e-3),
        timeout_s=30,
        what="the browser's camera at the gizmo preset",
    )
    shot(page, "gizmo_framed")
    start_px, _, per_mm = gizmo_arrow_px(studio, client, page, "x")
    box = page.locator("canvas").first.bounding_box()
    assert box is not None
    inside = box["x"] <= start_px[0] <= box["x"] + box["width"] and box["y"] <= start_px[1] <= box["y"] + box["height"]
    assert inside, f"the x arrow is drawn at {start_px} px, outside the canvas {box}"
    assert per_mm >= 15.0, f"1 mm of commanded push is only {per_mm:.1f} px of drag"

"""The probe gizmo: axis and travel rules as pure maps (hypothesis), and drags through the studio's gate."""

from __future__ import annotations

import time
import warnings

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from viser import _messages

from sim.protocol import ProbeProtocol
from tests.wait import wait_until
from tests.web.raw_client import RawClient
from web.probe_gizmo import (
    GIZMO_DRAWN_PER_COMMANDED,
    GIZMO_ROOT,
    GizmoError,
    allowed_axes,
    gizmo_axes,
    gizmo_limits_m,
    gizmo_position_m,
    offset_origin_m,
    offsets_from_gizmo_mm,
)

PROTOCOL = ProbeProtocol()
CASES = st.integers(min_value=1, max_value=18).map(PROTOCOL.case)
LIMITS_MM = st.floats(min_value=0.2, max_value=6.0)
METRES = st.floats(min_value=-0.05, max_value=0.05, allow_nan=False)


def test_each_case_allows_exactly_its_pushed_axes():
    for k in range(1, 19):
        case = PROTOCOL.case(k)
        expected = tuple(
            axis
            for axis, word in (("x", "x"), ("z", "z"))
            if f"push +{word}" in case.text or f"push −{word}" in case.text
        )
        assert allowed_axes(case) == expected, case.text
    assert allowed_axes(PROTOCOL.case(9)) == () and allowed_axes(PROTOCOL.case(3)) == ("x",)
    assert allowed_axes(PROTOCOL.case(7)) == ("z",) and allowed_axes(PROTOCOL.case(1)) == ("x", "z")


@given(CASES, LIMITS_MM)
def test_active_axes_and_limits_never_free_y_or_a_held_axis(case, limit_mm):
    active = gizmo_axes(case)
    limits = gizmo_limits_m(case, limit_mm)
    assert active[1] is False and limits[1] == (0.0, 0.0)
    for index, axis in ((0, "x"), (2, "z")):
        assert active[index] == (axis in allowed_axes(case))
        drawn_m = limit_mm / 1000.0 * GIZMO_DRAWN_PER_COMMANDED
        expected = (-drawn_m, drawn_m) if active[index] else (0.0, 0.0)
        assert limits[index] == pytest.approx(expected, abs=1e-15)


@given(CASES, LIMITS_MM, METRES, METRES, METRES)
def test_a_drag_sets_only_pushed_axes_clipped_to_the_travel(case, limit_mm, x_m, y_m, z_m):
    offsets = offsets_from_gizmo_mm((x_m, y_m, z_m), case, limit_mm)
    assert tuple(offsets) == allowed_axes(case), "held axes and y are never set by a drag"
    for axis, value in offsets.items():
        raw_mm = 1000.0 * (x_m if axis == "x" else z_m) / GIZMO_DRAWN_PER_COMMANDED
        assert -limit_mm <= value <= limit_mm
        assert value == pytest.approx(min(max(raw_mm, -limit_mm), limit_mm), abs=1e-9)


@given(CASES, LIMITS_MM, st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_the_gizmo_shows_the_target_it_would_set(case, limit_mm, fx, fz):
    target = (fx * limit_mm, fz * limit_mm)
    position = gizmo_position_m(target)
    assert position[1] == 0.0
    assert position[0] == pytest.approx(target[0] / 1000.0 * GIZMO_DRAWN_PER_COMMANDED), "drawn larger than pushed"
    back = offsets_from_gizmo_mm(position, case, limit_mm)
    for axis, value in back.items():
        assert value == pytest.approx(target[0] if axis == "x" else target[1], abs=1e-9)


@given(st.tuples(METRES, METRES, METRES), st.tuples(METRES, METRES, METRES))
def test_origin_plus_applied_offset_is_the_clamp(clamp, offset):
    origin = offset_origin_m(clamp, offset)
    assert origin[1] == clamp[1], "the offset never moves the origin along y"
    assert np.allclose(origin + np.array([offset[0], 0.0, offset[2]]), clamp, atol=1e-12)


@pytest.mark.parametrize("limit_mm", [0.0, -1.0, float("nan"), float("inf")])
def test_a_bad_travel_names_the_field(limit_mm):
    with pytest.raises(GizmoError) as info:
        gizmo_limits_m(PROTOCOL.case(1), limit_mm)
    assert info.value.field == "limit_mm" and "> 0" in info.value.allowed


@pytest.mark.parametrize("position", [(0.0, 0.0), (float("nan"), 0.0, 0.0), (0.0, 0.0, float("inf"))])
def test_a_bad_drag_position_names_the_field(position):
    with pytest.raises(GizmoError) as info:
        offsets_from_gizmo_mm(position, PROTOCOL.case(1), 3.0)
    assert info.value.field == "position_m" and "finite" in info.value.allowed


# ---- through a running studio: viser's dispatch, the GUI gate and the tab -----------------------------
def drag(client: RawClient, position_m: tuple[float, float, float]) -> None:
    client.send(
        _messages.TransformControlsUpdateMessage(
            name=f"{GIZMO_ROOT}/controls", wxyz=(1.0, 0.0, 0.0, 0.0), position=position_m, owner=""
        )
    )


def connect(studio) -> tuple[RawClient, int]:
    known = set(studio.server.get_clients())
    port = studio.server.get_port()
    client = RawClient(port, origin=f"http://127.0.0.1:{port}")
    client.announce()
    new = wait_until(lambda: set(studio.server.get_clients()) - known, timeout_s=30, what="the client to register")
    return client, next(iter(new))


def choose_case(probe, case: int) -> None:
    probe.case_dropdown.value = probe._case_option(case)
    wait_until(lambda: probe.selected_case == case, timeout_s=10, what=f"case {case}")


def test_the_gizmo_is_hidden_without_an_operator_or_a_pushed_axis(studio):
    probe, lock = studio.probe, studio.context.control.lock
    assert not probe.gizmo.visible, "nobody holds control"
    lock.take(777)
    try:
        choose_case(probe, 3)
        assert probe.gizmo.visible and tuple(probe.gizmo.controls.active_axes) == (True, False, False)
        limit_m = probe.protocol.push_amplitude_mm / 1000.0 * GIZMO_DRAWN_PER_COMMANDED
        assert tuple(map(tuple, probe.gizmo.controls.translation_limits)) == (
            (-limit_m, limit_m),
            (0.0, 0.0),
            (0.0, 0.0),
        )
        choose_case(probe, 7)
        assert tuple(probe.gizmo.controls.active_axes) == (False, False, True)
        choose_case(probe, 9)
        assert not probe.gizmo.visible, "case 9 holds both axes"
        choose_case(probe, 1)
        assert probe.gizmo.visible and probe.gizmo.controls.disable_rotations
    finally:
        lock.release(777)
    assert not probe.gizmo.visible, "control released"


def test_the_holders_drag_sets_the_target_and_the_sliders_follow(studio):
    probe, lock = studio.probe, studio.context.control.lock
    operator, operator_id = connect(studio)
    with operator:
        lock.take(operator_id)
        try:
            choose_case(probe, 3)  # push −x, hold z: a drag in z is ignored
            drag(operator, (-0.0015 * GIZMO_DRAWN_PER_COMMANDED, 0.004, 0.001))
            wait_until(lambda: probe.operator.target_mm[0] != 0.0, timeout_s=30, what="the drag")
            assert probe.operator.target_mm == pytest.approx((-1.5, 0.0), abs=1e-9), "x only, as dragged"
            # The callback sets the target, then the controls that show it: wait for the last of them.
            wait_until(lambda: probe.gizmo.controls.position[1] == 0.0, timeout_s=30, what="the gizmo re-shown")
            assert probe.x_slider.value == -1.5 and probe.z_slider.value == 0.0, "the sliders follow the drag"
            drawn = GIZMO_DRAWN_PER_COMMANDED
            assert tuple(probe.gizmo.controls.position) == pytest.approx((-0.0015 * drawn, 0.0, 0.0)), "held z, y back"
            drag(operator, (-0.02 * drawn, 0.0, 0.0))  # beyond the travel: the limit
            wait_until(lambda: probe.operator.target_mm[0] != -1.5, timeout_s=30, what="the second drag")
            limit = probe.protocol.push_amplitude_mm
            shown_m = -limit / 1000.0 * drawn
            wait_until(lambda: abs(probe.gizmo.controls.position[0] - shown_m) < 1e-12, timeout_s=30, what="re-shown")
            assert probe.operator.target_mm == pytest.approx((-limit, 0.0)) and probe.x_slider.value == -limit
            assert tuple(probe.gizmo.controls.position) == pytest.approx((-limit / 1000.0 * drawn, 0.0, 0.0))
            # The sliders (and the keys, through the same target) move the gizmo.
            probe.set_offset_mm("x", 1.0)
            assert tuple(probe.gizmo.controls.position) == pytest.approx((0.001 * drawn, 0.0, 0.0))
            probe._hotkey("z", 1)
            assert tuple(probe.gizmo.controls.position) == pytest.approx((0.001 * drawn, 0.0, limit / 1000.0 * drawn))
        finally:
            probe._zero_push()
            lock.release(operator_id)


def test_a_watchers_drag_changes_nothing(studio):
    probe, lock = studio.probe, studio.context.control.lock
    lock.take(777)  # someone else operates, so the gizmo is live
    try:
        choose_case(probe, 1)
        watcher, _ = connect(studio)
        with watcher:
            drag(watcher, (0.002, 0.0, -0.002))
            watcher.update(studio.train.mf_label, value=9)  # a watcher-usable control: proves the drag was seen
            wait_until(lambda: studio.train.mf_label.value == 9, timeout_s=30, what="the sentinel update")
        assert probe.operator.target_mm == (0.0, 0.0)
        assert tuple(probe.gizmo.controls.position) == (0.0, 0.0, 0.0) and probe.x_slider.value == 0.0
    finally:
        lock.release(777)


def test_the_gizmo_origin_follows_the_clamp(studio):
    probe = studio.probe
    frame = wait_until(lambda: studio.runner._frame, timeout_s=30, what="a frame")[0]
    model = studio.runner.episode.model
    probe.gizmo.follow(frame, model)
    clamp = frame.body_pos_m[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "left/gripper")]
    # The display thread follows newer frames of the held cell too: within its send tolerance of this one.
    assert np.allclose(probe.gizmo.origin_m, offset_origin_m(clamp, frame.line_offset_m), atol=1e-3)
    assert np.linalg.norm(probe.gizmo.origin_m) > 0.1, "at the clamp, not at the sleeve entrance"


def test_only_the_holders_browser_shows_the_gizmo(studio):
    probe, lock = studio.probe, studio.context.control.lock
    first, first_id = connect(studio)
    second, second_id = connect(studio)
    with first, second:
        wait_until(lambda: {first_id, second_id} <= probe.gizmo.hidden_for, timeout_s=30, what="watchers hidden")
        lock.take(first_id)
        try:
            assert first_id not in probe.gizmo.hidden_for and second_id in probe.gizmo.hidden_for
        finally:
            lock.release(first_id)
        assert {first_id, second_id} <= probe.gizmo.hidden_for, "nobody holds control: hidden everywhere"
        lock.take(second_id)
        try:
            assert first_id in probe.gizmo.hidden_for and second_id not in probe.gizmo.hidden_for
        finally:
            lock.release(second_id)


def test_the_holder_closing_the_browser_hides_the_gizmo(studio):
    probe, lock = studio.probe, studio.context.control.lock
    watcher, watcher_id = connect(studio)
    with watcher:
        holder, holder_id = connect(studio)
        lock.take(holder_id)
        choose_case(probe, 1)
        assert probe.gizmo.visible and holder_id not in probe.gizmo.hidden_for
        holder.close()
        wait_until(lambda: lock.holder is None, timeout_s=30, what="control released on close")
        wait_until(lambda: not probe.gizmo.visible, timeout_s=30, what="the gizmo hidden")
        assert watcher_id in probe.gizmo.hidden_for
        again, again_id = connect(studio)
        with again:
            wait_until(lambda: again_id in probe.gizmo.hidden_for, timeout_s=30, what="a new browser hidden")
            assert holder_id not in probe.gizmo.hidden_for, "a closed browser is forgotten"


def test_a_browser_that_closed_after_the_snapshot_gets_no_hide(studio):
    """A caller's client snapshot can outlive a browser: the hide must not be queued on its closed connection."""
    probe, lock = studio.probe, studio.context.control.lock
    holder, holder_id = connect(studio)
    lock.take(holder_id)
    assert holder_id not in probe.gizmo.hidden_for, "the holder's browser shows the gizmo"
    snapshot = studio.server.get_clients()
    holder.close()
    wait_until(lambda: holder_id not in studio.server.get_clients(), timeout_s=30, what="the browser gone")
    wait_until(lambda: lock.holder is None, timeout_s=30, what="control released on close")
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message="Queued a .* on a closed connection")
        probe.gizmo.show_only_to(snapshot, None)
    assert holder_id not in probe.gizmo.hidden_for, "no handle kept for a closed browser"


def test_stopping_the_studio_queues_nothing_on_its_closed_connections(services):
    """The studio stops while a browser operates: the operator's gizmo is hidden before the server closes,
    not by the disconnect that the server's stop causes (that would queue it on a stopped server)."""
    from web.studio import Studio

    studio = Studio(services, host="127.0.0.1", port=0, take_duration_s=1.0, countdown_s=0.2).start()
    lock = studio.context.control.lock
    holder, holder_id = connect(studio)
    with holder, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # the filter is process-wide: viser's callback threads record too
        lock.take(holder_id)
        choose_case(studio.probe, 3)
        assert studio.probe.gizmo.visible
        studio.stop()
        wait_until(lambda: lock.holder is None, timeout_s=30, what="control released")
        time.sleep(0.5)  # the disconnect callbacks run on viser's pool after the stop
    closed = [str(w.message) for w in caught if "closed connection" in str(w.message)]
    assert not closed, closed
    assert not studio.probe.gizmo.visible

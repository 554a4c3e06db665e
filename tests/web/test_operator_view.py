"""What the operator sees: one clock, self-refreshing lists with human names, named models, explained
conditions, the bore close-up and a replay that re-poses the cell."""

from __future__ import annotations

import re
import threading
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.conditions import CONDITION_LIMITS, PAPER_CONDITIONS
from sim.episode import Observation
from tests.wait import wait_until
from tests.web.support import store_model, synthetic_dataset
from web.autonomous_tab import QPOS_KEY, condition_text, conditions_help, custom_label
from web.bore_view import PX_PER_MM, SIZE_PX, bore_svg
from web.cell_runner import CellContext
from web.list_names import condition_name, dataset_label
from web.list_watch import ListWatcher
from web.scene import CellFrame
from web.train_tab import MAX_MODEL_NAME, ModelNameError, epochs_text, model_name


def test_conditions_are_explained_from_the_paper_table_and_custom_fields_carry_units_and_ranges():
    text = conditions_help()
    for number, condition in PAPER_CONDITIONS.items():
        assert f"**{number}**: {condition_text(condition)}" in text
    assert f"x offset {PAPER_CONDITIONS[1].x_offset_mm:g} mm" in condition_text(PAPER_CONDITIONS[1])
    label = custom_label()
    for field, unit in (("x_offset_mm", "mm"), ("z_offset_mm", "mm"), ("sleeve_roll_deg", "°")):
        assert f"[{unit}] ±{CONDITION_LIMITS[field]:g}" in label


def test_custom_condition_field_takes_its_range_from_the_condition_limits(studio):
    custom = studio.autonomous.custom
    limits = tuple(CONDITION_LIMITS[f] for f in ("x_offset_mm", "z_offset_mm", "sleeve_roll_deg"))
    assert tuple(custom.max) == limits and tuple(custom.min) == tuple(-v for v in limits)


def test_paper_conditions_are_named_by_number_and_others_by_their_offsets():
    assert condition_name(PAPER_CONDITIONS[2].to_dict()) == "cond 2"
    assert condition_name({"x_offset_mm": 1.5, "z_offset_mm": 0.0, "sleeve_roll_deg": 2.0}) == "x 1.5 z 0 roll 2"


def test_model_names_are_stripped_limited_and_optional():
    assert model_name("  pilot A  ") == "pilot A"
    assert model_name("   ") is None
    with pytest.raises(ModelNameError) as raised:
        model_name("x" * (MAX_MODEL_NAME + 1))
    assert raised.value.field == "model_name" and str(MAX_MODEL_NAME) in raised.value.allowed


def test_epochs_text_reads_either_metrics_layout():
    assert epochs_text({"epochs_asked": 100, "epochs_chosen": 60}) == "epochs 100 asked, 60 chosen"
    assert epochs_text({"params": {"epochs": 80, "epochs_selected": 40}}) == "epochs 80 asked, 40 chosen"
    assert epochs_text({}) == "epochs ? asked, ? chosen"


@given(st.floats(-0.012, 0.012), st.floats(-0.012, 0.012))
def test_bore_section_draws_the_tip_at_its_magnified_position(x_m, z_m):
    svg = bore_svg(
        np.array([x_m, 0.0, z_m]),
        np.zeros(3),
        bore_radius_m=0.0095,
        line_radius_m=0.009,
        insertion_depth_m=0.01,
    )
    circles = re.findall(r"<circle cx='([\d.]+)' cy='([\d.]+)' r='([\d.]+)'", svg)
    (bx, by, br), (tx, ty, tr) = ((float(a), float(b), float(c)) for a, b, c in circles)
    assert (bx, by) == (SIZE_PX / 2, SIZE_PX / 2) and br == pytest.approx(9.5 * PX_PER_MM, abs=0.05)
    assert tx == pytest.approx(SIZE_PX / 2 + x_m * 1e3 * PX_PER_MM, abs=0.06)
    assert ty == pytest.approx(SIZE_PX / 2 - z_m * 1e3 * PX_PER_MM, abs=0.06), "z is drawn up"
    fits = np.hypot(x_m, z_m) + 0.009 <= 0.0095 + 1e-6
    tip_fill = re.findall(r"fill='(#[0-9a-f]+)' fill-opacity", svg)
    assert tip_fill == (["#1f77b4"] if fits else ["#d62728"]), "a tip that does not fit the bore is red"


def test_lists_refresh_by_themselves_with_human_names(studio, services):
    watcher = studio.lists
    assert watcher is not None
    assert not watcher.poll(), "nothing changed since the studio started"
    row = services.datasets.store(synthetic_dataset(), origin="upload", name="pilot <b>A</b>")
    assert watcher.poll()
    assert dataset_label(services.datasets.get(row.id)) in studio.train.dataset_dropdown.options
    assert any(o.startswith("pilot <b>A</b> · line A · ") for o in studio.train.dataset_dropdown.options)
    assert not watcher.poll()


def test_list_watcher_refuses_a_non_positive_period(services):
    with pytest.raises(ValueError, match="poll_s"):
        ListWatcher(services, poll_s=0)


def test_named_model_reports_validation_accuracy_and_asked_and_chosen_epochs(studio, services):
    dataset_id = services.datasets.store(synthetic_dataset(), origin="upload", name="synthetic").id
    tab = studio.train
    tab.refresh()
    tab.epochs.value = 10
    tab.model_name.value = "pilot <i>one</i>"
    tab.start_training([dataset_id])
    model_id = tab.training_done.result(timeout=120)
    model = services.models.get(model_id)
    assert model.name == "pilot <i>one</i>"
    status = tab.train_status.content
    assert "validation accuracy" in status and "training accuracy" not in status
    assert "epochs 10 asked, 10 chosen" in status
    assert "<i>" not in status, "the name is escaped where it is shown"
    wait_until(  # the autonomous tab's list refreshes by itself (list watcher)
        lambda: any(o.startswith("pilot <i>one</i> · val ") for o in studio.autonomous.model_dropdown.options),
        timeout_s=30,
        what="the new model in the autonomous tab's list",
    )


def test_run_panel_and_overlay_share_the_episode_clock_and_replay_re_poses_the_cell(studio, services):
    model_id = store_model(services)
    tab = studio.autonomous
    tab.refresh()
    tab.speed_dropdown.value = "as fast as possible"
    task = tab.start_run(model_id=model_id, max_time_s=1.5)
    tab.run_done.result(timeout=120)
    assert task.result is not None, task.error
    final = f"t = {task.result.insertion_time_s:.2f} s"
    # The last frame of the run is published after the result: both views end on the result's time.
    wait_until(lambda: final in studio._scene._distance.text, timeout_s=30, what="the overlay's final time")
    assert final in tab.live.content
    assert "Tip in the bore" in tab.bore.content
    assert "largest 1 ms sample" in tab.banner.content

    run_id = tab.last_run_id
    trace = services.runs.trace(run_id)
    assert trace[QPOS_KEY].shape == (len(trace["time_s"]), studio.runner.episode.model.nq)
    tab.load_replay(tab.replay_choice("run", run_id))
    assert not studio._scene.visible and tab._replay_scene is not None and tab._replay_scene.visible
    first, last = tab.replay_frame(0), tab.replay_frame(len(trace["time_s"]) - 1)
    assert first is not None and last is not None
    assert not np.allclose(first.body_pos_m, last.body_pos_m, atol=1e-4), "the arms move between replay frames"
    assert not np.allclose(first.line_vertices_m, last.line_vertices_m, atol=1e-4)
    tab.show_replay_time(float(trace["time_s"][-1]))
    body = next(iter(tab._replay_scene._frames))
    assert np.allclose(tab._replay_scene._frames[body].position, last.body_pos_m[body], atol=1e-6)
    tab.close_replay()
    assert studio._scene.visible and not tab._replay_scene.visible


def test_replay_shows_the_cell_as_it_was_live_for_a_run_under_another_condition(studio, services, monkeypatch):
    """A run under condition 2 (the live cell starts in 1, so the run's reset builds a new MjData) is replayed
    after the live cell went back to condition 1: every trace row re-poses arms and line as they were live."""
    live: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    tick = CellContext.tick

    def recording_tick(self: CellContext, observation: Observation) -> bool:
        if studio.runner.current_task == "autonomous":
            episode = self.episode
            live[float(observation.time_s)] = (episode.data.xpos.copy(), episode.line_vertices_m())
        return tick(self, observation)

    monkeypatch.setattr(CellContext, "tick", recording_tick)
    model_id = store_model(services)
    tab = studio.autonomous
    tab.refresh()
    tab.condition_dropdown.value = "2"
    tab.speed_dropdown.value = "as fast as possible"
    task = tab.start_run(model_id=model_id, max_time_s=1.0)
    tab.run_done.result(timeout=300)
    assert task.result is not None, task.error
    monkeypatch.setattr(CellContext, "tick", tick)
    studio.context.reset_cell(condition=PAPER_CONDITIONS[1])
    wait_until(
        lambda: studio.runner.episode.cell.condition == PAPER_CONDITIONS[1] and studio.runner.current_task == "idle",
        timeout_s=120,
        what="the live cell back in condition 1",
    )

    trace = services.runs.trace(tab.last_run_id)
    tab.load_replay(tab.replay_choice("run", tab.last_run_id))
    times = trace["time_s"]
    rows = [int(i) for i in np.linspace(0, len(times) - 1, 12)]
    assert all(float(times[i]) in live for i in rows), "every trace row is a live control step"
    for i in rows:
        frame = tab.replay_frame(i)
        assert frame is not None
        body_pos_m, line_vertices_m = live[float(times[i])]
        np.testing.assert_allclose(frame.body_pos_m, body_pos_m, atol=5e-5, err_msg=f"arms at row {i}")
        np.testing.assert_allclose(frame.line_vertices_m, line_vertices_m, atol=5e-5, err_msg=f"line at row {i}")
    first, last = tab.replay_frame(0), tab.replay_frame(len(times) - 1)
    assert first is not None and last is not None
    gripper = studio.runner.episode.model.body("left/gripper").id
    assert np.linalg.norm(last.body_pos_m[gripper] - first.body_pos_m[gripper]) > 1e-3, "the line arm advances"


def test_overlapping_scrubber_callbacks_leave_the_newest_position_drawn(studio, services, monkeypatch):
    """viser runs every scrubber update's callback on its own pool thread: a slow draw of an older position
    must not finish over the newer one."""
    model_id = store_model(services)
    tab = studio.autonomous
    tab.refresh()
    tab.speed_dropdown.value = "as fast as possible"
    task = tab.start_run(model_id=model_id, max_time_s=1.0)
    tab.run_done.result(timeout=300)
    assert task.result is not None, task.error
    tab.load_replay(tab.replay_choice("run", tab.last_run_id))
    scene, times = tab._replay_scene, tab._replay["time_s"]
    assert scene is not None
    first, last = tab.replay_frame(0), tab.replay_frame(len(times) - 1)
    assert first is not None and last is not None
    gripper = scene.model.body("left/gripper").id
    assert not np.allclose(first.body_pos_m[gripper], last.body_pos_m[gripper], atol=1e-4), "the two ends differ"

    update, entered, calls = scene.update, threading.Event(), [0]

    def slow_first_update(frame: CellFrame) -> None:
        calls[0] += 1
        if calls[0] == 1:
            entered.set()
            time.sleep(0.5)  # the older position's draw is still going when the newer position arrives
        update(frame)

    monkeypatch.setattr(scene, "update", slow_first_update)
    callbacks = list(tab.scrubber._impl.update_cb)

    def scrub_to(time_s: float) -> None:
        """What viser does with one browser update: store the value (the event loop), then run the callbacks
        (a pool thread). Assigning ``scrubber.value`` here instead would run them at once in this thread."""
        tab.scrubber._impl.value = time_s
        for callback in callbacks:
            callback(None)

    older = threading.Thread(target=scrub_to, args=(float(times[-1]),))
    older.start()
    assert entered.wait(timeout=30)
    newer = threading.Thread(target=scrub_to, args=(float(times[0]),))
    newer.start()
    older.join(timeout=30)
    newer.join(timeout=30)
    np.testing.assert_allclose(scene._frames[gripper].position, first.body_pos_m[gripper], rtol=0, atol=1e-12)
    assert f"t = {times[0]:.3f} s" in tab.replay_text.content

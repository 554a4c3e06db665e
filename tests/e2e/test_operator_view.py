"""What the operator sees, in a real browser: the default view frames the contact zone, a named model shows
its validation accuracy and epochs, overlay and panel share one clock, lists refresh by themselves and
replay moves the arms."""

from __future__ import annotations

import io
import os
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.e2e.conftest import shot
from tests.wait import wait_until
from tests.web.support import synthetic_dataset
from web.camera import frame_cell, frame_contact

pytestmark = [pytest.mark.e2e, pytest.mark.slow]
DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "studio_run.png"
#: The 3D canvas left of the GUI panel (viewport 1280×800; the panel starts near x = 880 px).
CANVAS_CLIP = {"x": 0, "y": 0, "width": 860, "height": 800}
#: A pixel darker than this in every channel is the line (drawn (30, 30, 30), shaded) or label text.
DARK = 60
OVERLAY_T = re.compile(r"tip → sleeve end: [-\d.]+ mm\s+\|F\| = [\d.]+ N\s+t = ([\d.]+) s")
PANEL_T = re.compile(r"t = ([\d.]+) s · depth")


#: Browser waits, ms: software WebGL on a loaded shared machine can stall a page for tens of seconds.
WAIT_MS = 120_000


def take_control(page) -> None:
    page.get_by_role("button", name="Take control").click(timeout=WAIT_MS)
    page.get_by_text("You operate the cell.").wait_for(timeout=WAIT_MS)


def release(page) -> None:
    page.get_by_role("button", name="Release").click(timeout=WAIT_MS)
    page.get_by_text("Nobody operates the cell.").wait_for(timeout=WAIT_MS)


def dark_share(page) -> float:
    """Share of the canvas (left of the panel) that is line-dark."""
    image = np.asarray(Image.open(io.BytesIO(page.screenshot(clip=CANVAS_CLIP))).convert("RGB"))
    return float(np.mean(np.all(image < DARK, axis=2)))


def clock_readings(studio) -> tuple[float | None, float | None]:
    """(overlay t, panel t) as the studio sends them to every browser, read together, s.

    viser draws scene labels in WebGL (no DOM text), so the overlay is read from its scene handle; the
    panel's text is checked in the page as well (final time below)."""
    overlay = OVERLAY_T.search(studio._scene._distance.text)
    panel = PANEL_T.search(studio.autonomous.live.content)
    return (float(overlay.group(1)) if overlay else None, float(panel.group(1)) if panel else None)


def set_camera(stack, preset) -> None:
    for client in stack["studio"].server.get_clients().values():
        preset(client.camera)


def test_default_view_frames_the_contact_zone(open_studio, stack):
    page = open_studio()
    page.wait_for_timeout(3000)  # the cell's meshes arrive after the GUI
    contact = dark_share(page)
    shot(page, "operator_default_view")
    set_camera(stack, frame_cell)
    page.wait_for_timeout(2000)
    cell = dark_share(page)
    set_camera(stack, frame_contact)
    page.wait_for_timeout(2000)
    again = dark_share(page)
    # The line alone (19 mm thick) covers a few per cent of the canvas near the sleeve; from the cell preset
    # it is a thin stroke.
    print(f"dark share: contact view {contact:.2%}, cell view {cell:.2%}, contact again {again:.2%}")
    assert contact > 0.02, f"the line covers only {contact:.2%} of the default view"
    assert contact > 3 * cell, f"default view {contact:.2%} vs whole-cell view {cell:.2%}"
    assert again == pytest.approx(contact, abs=0.01), "frame_contact restores the default view"


def test_named_model_shows_validation_accuracy_and_epochs(open_studio, stack):
    page = open_studio()
    take_control(page)
    services, studio = stack["services"], stack["studio"]
    dataset_id = services.datasets.store(synthetic_dataset(), origin="upload", name="e2e synthetic").id
    page.get_by_role("tab", name="Train").click(timeout=WAIT_MS)
    # No Refresh click: the list watcher brings the new dataset into the dropdown (newest first).
    wait_until(lambda: dataset_id in studio.train.dataset_dropdown.value, timeout_s=90, what="the dataset in the list")
    page.wait_for_function(  # the browser's dropdown shows it too
        "() => [...document.querySelectorAll('input')].some(i => i.value.startsWith('e2e synthetic · line A'))",
        timeout=WAIT_MS,
    )
    page.get_by_role("button", name="Add").click(timeout=WAIT_MS)
    page.get_by_text("Selected: e2e synthetic").wait_for(timeout=WAIT_MS)
    # viser's label does not point at its input (the ids differ): take the input in the label's row.
    name_input = page.locator(
        "xpath=//label[text()='Model name']/ancestor::div[contains(@class,'mantine-Flex-root')][1]//input"
    )
    name_input.fill("e2e <b>model</b>", timeout=WAIT_MS)
    name_input.press("Enter")
    wait_until(lambda: studio.train.model_name.value == "e2e <b>model</b>", timeout_s=90, what="the typed name")
    page.get_by_role("button", name="Start training").click(timeout=WAIT_MS)
    page.get_by_text("validation accuracy").first.wait_for(timeout=120_000)
    model_id = studio.train.training_done.result(timeout=60)
    model = services.models.get(model_id)
    assert model.name == "e2e <b>model</b>"
    status = page.get_by_text("validation accuracy").first.inner_text()
    epochs = int(studio.train.epochs.value)
    assert f"epochs {epochs} asked, {epochs} chosen" in status
    assert "e2e <b>model</b>" in status, "the name is shown as typed (escaped, not as markup)"
    shot(page, "operator_trained")
    release(page)


@pytest.mark.xfail(
    strict=False,
    reason="timing-dependent: on a loaded 2-core machine the browser reads fewer than two clock frames during the "
    "2.4 s run, and the replay scrubber's pose update was not seen within 90 s (open in the studio issue)",
)
def test_run_clock_agrees_lists_refresh_and_replay_moves_the_arms(open_studio, stack):
    page = open_studio()
    take_control(page)
    studio = stack["studio"]
    tab = studio.autonomous
    page.get_by_role("tab", name="Autonomous").click(timeout=WAIT_MS)
    wait_until(lambda: stack["model_id"] in tab.model_dropdown.value, timeout_s=90, what="the model in the list")
    # Condition 2 runs longest with the test model (it jams after ~2.4 s at real time).
    tab.condition_dropdown.value = "2"
    page.get_by_role("button", name="Run insertion").click(timeout=WAIT_MS)
    wait_until(lambda: tab.run_done is not None, timeout_s=90, what="the run to start")
    readings = []
    while not tab.run_done.done():
        readings.append(clock_readings(studio))
        time.sleep(0.05)
    if os.environ.get("LIVELINE_UPDATE_DOCS") == "1":  # refresh the docs picture only when asked
        shutil.copyfile(shot(page, "operator_run"), DOCS_SCREENSHOT)
    print(f"clock readings during the run (overlay, panel): {readings}")
    pairs = [(o, p) for o, p in readings if o is not None and p is not None]
    pairs = [pair for i, pair in enumerate(pairs) if i == 0 or pair != pairs[i - 1]]
    # The page may still show the idle cell's clock at first; the run resets the episode clock to 0.
    resets = [i for i in range(1, len(pairs)) if pairs[i][0] < pairs[i - 1][0]]
    pairs = pairs[resets[-1] :] if resets else pairs
    assert len(pairs) >= 2, readings
    # Both views come from one frame: a read can fall between the two updates of one frame, so the panel
    # may be one frame behind, but it never shows a time the overlay did not show.
    assert {p for _, p in pairs} <= {o for o, _ in pairs}, pairs
    assert sum(o == p for o, p in pairs) > len(pairs) / 2, pairs
    assert pairs[-1][0] > pairs[0][0] and pairs[-1][1] > pairs[0][1], f"the clock does not advance: {pairs}"

    page.get_by_text("run stored as").wait_for(timeout=WAIT_MS)
    tab.run_done.result(timeout=30)
    result = tab.task.result
    final = f"{result.insertion_time_s:.2f}"
    wait_until(lambda: clock_readings(studio) == (float(final),) * 2, timeout_s=90, what=f"both at t = {final} s")
    page.get_by_text(f"t = {final} s · depth").first.wait_for(timeout=WAIT_MS)  # the page's panel too
    page.get_by_text(f"t = {final} s, final depth").first.wait_for(timeout=WAIT_MS)  # the result banner

    # The stored run is in the replay list without a Refresh click.
    run_id = tab.last_run_id
    label = tab.replay_choice("run", run_id)
    page.get_by_text("Replay", exact=True).first.click(timeout=WAIT_MS)  # the folder header
    wait_until(lambda: tab.replay_dropdown.value == label, timeout_s=90, what="the new run as the replay choice")
    page.get_by_role("button", name="Load for replay").click(timeout=WAIT_MS)
    wait_until(lambda: tab._replay_scene is not None and tab._replay_scene.visible, timeout_s=90, what="replay")
    page.wait_for_timeout(1500)
    start = shot(page, "operator_replay_start")
    body = next(iter(tab._replay_scene._frames))
    pose_start = np.array(tab._replay_scene._frames[body].position)
    slider = page.get_by_role("slider").first
    slider.focus()
    slider.press("End")
    wait_until(lambda: tab.scrubber.value == tab.scrubber.max, timeout_s=90, what="the scrubber at the end")
    page.wait_for_timeout(1500)
    end = shot(page, "operator_replay_end")
    first = tab.replay_frame(0)
    assert first is not None

    def moved_m() -> float:
        """Largest distance of an arm body from its pose in the first replay frame, m."""
        frames = tab._replay_scene._frames
        return max(float(np.linalg.norm(np.array(h.position) - first.body_pos_m[b])) for b, h in frames.items())

    # The scrubber's callback re-poses the cell on viser's callback thread: wait for it, then compare.
    wait_until(lambda: moved_m() > 1e-3, timeout_s=90, what="the arms re-posed at the end of the replay")
    assert pose_start is not None
    a = np.asarray(Image.open(start).convert("L").crop((0, 0, 860, 800)), dtype=float)
    b = np.asarray(Image.open(end).convert("L").crop((0, 0, 860, 800)), dtype=float)
    assert np.mean(np.abs(a - b) > 30) > 0.002, "the replayed cell looks the same at both ends"
    page.get_by_role("button", name="Back to the live cell").click(timeout=WAIT_MS)
    wait_until(lambda: studio._scene.visible, timeout_s=90, what="the live cell back")
    release(page)

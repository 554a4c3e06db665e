"""What the operator sees, in a real browser: the default view frames the contact zone, a named model shows
its validation accuracy and epochs, overlay and panel share one clock, lists refresh by themselves and
replay moves the arms."""

from __future__ import annotations

import io
import os
import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import msgspec
import numpy as np
import pytest
import zstandard
from PIL import Image

from tests.e2e.conftest import shot
from tests.wait import wait_until
from tests.web.support import synthetic_dataset
from web.camera import frame_cell, frame_contact
from web.scene import POSE_TOLERANCE, CellFrame

if TYPE_CHECKING:
    from playwright.sync_api import FloatRect, Page, WebSocket

    from web.studio import Studio

pytestmark = [pytest.mark.e2e, pytest.mark.slow]
DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "studio_run.png"
#: The 3D canvas left of the GUI panel (viewport 1280×800; the panel starts near x = 880 px).
CANVAS_CLIP: FloatRect = {"x": 0, "y": 0, "width": 860, "height": 800}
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


def canvas_rgb(page: Page) -> np.ndarray:
    """(800, 860, 3) screenshot of the canvas left of the panel, uint8 RGB."""
    return np.asarray(Image.open(io.BytesIO(page.screenshot(clip=CANVAS_CLIP))).convert("RGB"))


def dark_share(page: Page) -> float:
    """Share of the canvas (left of the panel) that is line-dark."""
    return float(np.mean(np.all(canvas_rgb(page) < DARK, axis=2)))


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


def viser_messages(payload: bytes) -> list[dict[str, Any]]:
    """The messages of one websocket frame from the studio, as dicts with their ``type``; arrays as flat numpy.

    viser's wire format: the msgpack size and the compressed size (little-endian uint64 each), the
    zstd-compressed msgpack ``{"messages": [...], "binaryBufferLengths": [...]}``, then the arrays' raw bytes,
    each 8-byte aligned, which the messages name as ``{"__binary_index": i, "dtype": ...}``."""
    size, compressed = (int.from_bytes(payload[i : i + 8], "little") for i in (0, 8))
    inner = zstandard.ZstdDecompressor().decompress(payload[16 : 16 + compressed], max_output_size=size)
    decoded = msgspec.msgpack.decode(inner)
    buffers, offset = [], 16 + compressed
    for length in decoded.get("binaryBufferLengths", ()):
        offset += (8 - offset % 8) % 8
        buffers.append(payload[offset : offset + length])
        offset += length

    def arrays(value: Any) -> Any:
        if isinstance(value, dict):
            if "__binary_index" in value:
                return np.frombuffer(buffers[value["__binary_index"]], dtype=value["dtype"])
            return {k: arrays(v) for k, v in value.items()}
        return [arrays(v) for v in value] if isinstance(value, list) else value

    return [arrays(message) for message in decoded["messages"]]


@dataclass
class PageModel:
    """What the received messages have set in the page so far: scene node and GUI properties by name/uuid
    (as viser names them on the wire: a markdown's text is ``_markdown``)."""

    scene: dict[str, dict[str, Any]] = field(default_factory=dict)
    gui: dict[str, dict[str, Any]] = field(default_factory=dict)

    def apply(self, message: dict[str, Any]) -> None:
        kind = message["type"]
        if kind == "SetPositionMessage":
            self.scene.setdefault(message["name"], {})["position"] = tuple(message["position"])
        elif kind == "SetOrientationMessage":
            self.scene.setdefault(message["name"], {})["wxyz"] = tuple(message["wxyz"])
        elif kind == "SceneNodeUpdateMessage":
            self.scene.setdefault(message["name"], {}).update(message["updates"])
        elif kind == "RemoveSceneNodeMessage":
            self.scene.pop(message["name"], None)
        elif kind == "GuiUpdateMessage":
            self.gui.setdefault(message["uuid"], {}).update(message["updates"])
        elif kind == "GuiRemoveMessage":
            self.gui.pop(message["uuid"], None)
        elif "props" in message and "name" in message:  # a scene node (re)created
            self.scene[message["name"]] = dict(message["props"])
        elif "props" in message and "uuid" in message:  # a GUI control created
            self.gui[message["uuid"]] = dict(message["props"])


class BrowserWire:
    """Every websocket frame one page received from the studio, decoded, in arrival order, and the page
    model they have built so far.

    Playwright's sync API delivers the frames while the test is inside a Playwright call: wait with
    :meth:`until` (or ``page.wait_for_timeout``), not ``time.sleep``."""

    def __init__(self, page_url: str) -> None:
        self._host = page_url.split("//", 1)[1].split("/", 1)[0].split("?", 1)[0]
        self.frames: list[list[dict[str, Any]]] = []
        self.model = PageModel()

    def attach(self, websocket: WebSocket) -> None:
        if self._host in websocket.url:
            websocket.on("framereceived", self._received)

    def _received(self, payload: bytes | str) -> None:
        if isinstance(payload, bytes):
            messages = viser_messages(payload)
            self.frames.append(messages)
            for message in messages:
                self.model.apply(message)

    def series(self, read: Callable[[PageModel], Any], *, since: int = 0) -> list[Any]:
        """``read(page model)`` after each received frame from frame ``since`` on."""
        model, values = PageModel(), []
        for i, frame in enumerate(self.frames):
            for message in frame:
                model.apply(message)
            if i >= since:
                values.append(read(model))
        return values

    def until(self, page: Page, read: Callable[[PageModel], Any], what: str) -> Any:
        """Wait until ``read(page model)`` is truthy while the page keeps receiving; return it."""

        def received() -> Any:
            page.wait_for_timeout(100)
            return read(self.model)

        return wait_until(received, timeout_s=WAIT_MS / 1000, interval_s=0.0, what=what)


def run_segment(times: list[Any], start: Callable[[Any], float], final: Any, *, before: int = 0) -> list[Any]:
    """The run's part of a sequence of clock values: from ``before`` items before the run's reset (the last
    decrease of ``start(item)``) to the first ``final`` item."""
    resets = [i for i in range(1, len(times)) if start(times[i]) < start(times[i - 1])]
    segment = times[max(0, resets[-1] - before) :] if resets else times
    return segment[: segment.index(final) + 1] if final in segment else segment


def clock_times(studio: Studio) -> Callable[[PageModel], tuple[float | None, float | None]]:
    """A reader of (overlay t, panel t) in the page model, s (None where the text shows no time yet)."""
    assert studio._scene is not None and studio.autonomous is not None
    overlay_name, panel_uuid = studio._scene._distance.name, studio.autonomous.live._impl.uuid

    def read(model: PageModel) -> tuple[float | None, float | None]:
        overlay = OVERLAY_T.search(str(model.scene.get(overlay_name, {}).get("text", "")))
        panel = PANEL_T.search(str(model.gui.get(panel_uuid, {}).get("_markdown", "")))
        return (float(overlay.group(1)) if overlay else None, float(panel.group(1)) if panel else None)

    return read


def orange_centroid_px(page: Page) -> np.ndarray | None:
    """(x, y) centroid of the line arm's orange pixels in the canvas (None when none show), px."""
    image = canvas_rgb(page).astype(int)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    mask = (r > 110) & (r > g + 30) & (g > b + 45)  # the arm's (217, 140, 38), shaded; not the red force arrow
    if mask.sum() < 200:
        return None
    ys, xs = np.nonzero(mask)
    return np.array([xs.mean(), ys.mean()])


def settled_centroid_px(page: Page, what: str) -> np.ndarray:
    """The orange centroid once two screenshots 0.5 s apart agree within 0.3 px (the pose has been drawn)."""
    last: list[np.ndarray | None] = [orange_centroid_px(page)]

    def settled() -> list[np.ndarray]:
        page.wait_for_timeout(500)
        now, before = orange_centroid_px(page), last[0]
        last[0] = now
        return [now] if now is not None and before is not None and np.linalg.norm(now - before) < 0.3 else []

    return wait_until(settled, timeout_s=WAIT_MS / 1000, interval_s=0.0, what=what)[0]


def test_run_clock_agrees_lists_refresh_and_replay_moves_the_arms(open_studio, stack):
    studio = stack["studio"]
    wire = BrowserWire(studio.url)
    page = open_studio(on_websocket=wire.attach)
    take_control(page)
    tab = studio.autonomous
    page.get_by_role("tab", name="Autonomous").click(timeout=WAIT_MS)
    wait_until(lambda: stack["model_id"] in tab.model_dropdown.value, timeout_s=90, what="the model in the list")
    # Condition 2 runs longest with the test model (it jams after ~2.4 s at real time).
    tab.condition_dropdown.value = "2"
    published: list[float] = []  # every frame's time the display thread handed to the views, in order
    studio.runner.on_frame(lambda frame, _model: published.append(frame.time_s))
    since = len(wire.frames)
    page.get_by_role("button", name="Run insertion").click(timeout=WAIT_MS)
    wait_until(lambda: tab.run_done is not None, timeout_s=90, what="the run to start")
    while not tab.run_done.done():
        page.wait_for_timeout(100)  # the page keeps receiving; the wire records it
    page.get_by_text("run stored as").wait_for(timeout=WAIT_MS)
    tab.run_done.result(timeout=30)
    if os.environ.get("LIVELINE_UPDATE_DOCS") == "1":  # refresh the docs picture only when asked
        shutil.copyfile(shot(page, "operator_run"), DOCS_SCREENSHOT)
    result = tab.task.result
    final = float(f"{result.insertion_time_s:.2f}")
    read_clock = clock_times(studio)
    # After the run both views show its final time in the page, and stay there (no reset to t = 0.00 s).
    wire.until(page, lambda m: read_clock(m) == (final, final), what=f"both clocks at t = {final} s in the page")
    page.get_by_text(f"t = {final:.2f} s · depth").first.wait_for(timeout=WAIT_MS)  # the panel as drawn
    page.get_by_text(f"t = {final:.2f} s, final depth").first.wait_for(timeout=WAIT_MS)  # the result banner

    # The clock as the page received it: the state after each websocket frame, from the run's reset on;
    # the published frames from one before it (the first state of the run may still show the idle panel).
    states = [s for s in wire.series(read_clock, since=since) if None not in s]
    states = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    run_states = run_segment(states, lambda s: s[0], (final, final))
    shown = [float(f"{t:.2f}") for t in published]  # as both views print it; repeats read as one frame
    shown = [t for i, t in enumerate(shown) if i == 0 or t != shown[i - 1]]
    run_frames = run_segment(shown, float, final, before=1)
    print(f"page clock during the run (overlay, panel), {len(run_states)} states: {run_states}")
    print(f"published during the run, {len(run_frames)} frames: {run_frames}; {len(wire.frames) - since} ws frames")
    assert len(run_states) >= 2, f"the page saw fewer than 2 clock states during the run: {states}"
    assert run_states[-1][0] > run_states[0][0], f"the clock does not advance in the page: {run_states}"
    # One clock: overlay and panel come from the same frames, and after each websocket frame the page shows
    # them at most one published frame apart (a frame's two updates can straddle two websocket frames).
    index = {t: i for i, t in enumerate(run_frames)}
    for overlay, panel in run_states:
        assert overlay in index and panel in index, f"({overlay}, {panel}) is not a published frame: {run_frames}"
        assert abs(index[overlay] - index[panel]) <= 1, f"overlay {overlay} s, panel {panel} s: {run_states}"

    # The stored run is in the replay list, in the page too, without a Refresh click.
    label = tab.replay_choice("run", tab.last_run_id)
    page.get_by_text("Replay", exact=True).first.click(timeout=WAIT_MS)  # the folder header
    page.wait_for_function(
        "label => [...document.querySelectorAll('input')].some(i => i.value === label)", arg=label, timeout=WAIT_MS
    )
    page.get_by_role("button", name="Load for replay").click(timeout=WAIT_MS)
    wait_until(lambda: tab._replay_scene is not None and tab._replay_scene.visible, timeout_s=90, what="replay")
    times = tab._replay["time_s"]
    first, last = tab.replay_frame(0), tab.replay_frame(len(times) - 1)
    assert first is not None and last is not None
    gripper = tab._replay_scene.model.body("left/gripper").id
    text_uuid = tab.replay_text._impl.uuid
    # Look at the line arm from +x, close, its gripper left of the canvas centre (the arm reaches to +y, under
    # the panel): the replay moves the gripper ~17 mm along −y. Position first: viser's client camera moves
    # its look-at point along with a new position (by the browser's last reported pose), so only this
    # order gives the same view every time.
    look_at = (first.body_pos_m[gripper] + last.body_pos_m[gripper]) / 2 + np.array([0.0, 0.06, 0.0])
    for client in studio.server.get_clients().values():
        client.camera.position = tuple(float(v) for v in look_at + np.array([0.3, 0.0, 0.1]))
        client.camera.look_at = tuple(float(v) for v in look_at)

    bodies = {b: handle.name for b, handle in tab._replay_scene._frames.items()}
    line_node = tab._replay_scene._line.name

    def shows(model: PageModel, frame: CellFrame) -> bool:
        """The page model holds ``frame``'s arms (the gripper exactly, every body within the scene's send
        tolerance) and line (float32 points)."""
        pos = {b: model.scene.get(name, {}).get("position", (np.nan,) * 3) for b, name in bodies.items()}
        points = np.asarray(model.scene.get(line_node, {}).get("points", ()), dtype=float)
        return (
            np.allclose(pos[gripper], frame.body_pos_m[gripper], rtol=0.0, atol=1e-12)
            and all(np.allclose(p, frame.body_pos_m[b], rtol=0.0, atol=2 * POSE_TOLERANCE) for b, p in pos.items())
            and points.size == frame.line_vertices_m.size
            and np.allclose(points.reshape(-1, 3), frame.line_vertices_m, rtol=0.0, atol=1e-6)
        )

    def scrub(key: str, row: int) -> np.ndarray:
        """Press ``key`` on the timeline; wait until the page received row ``row``'s text, arms and line;
        return where the line arm is drawn (its orange centroid), px."""
        frame = tab.replay_frame(row)
        assert frame is not None
        slider = page.get_by_role("slider").first
        slider.focus(timeout=WAIT_MS)
        slider.press(key, timeout=WAIT_MS)
        t = f"t = {times[row]:.3f} s"
        wire.until(
            page,
            lambda m: t in str(m.gui.get(text_uuid, {}).get("_markdown", "")) and shows(m, frame),
            what=f"the page to receive the cell at {t}",
        )
        assert tab.scrubber.value == times[row]
        return settled_centroid_px(page, f"the arm drawn at {t}")

    start_px = scrub("Home", 0)
    start = shot(page, "operator_replay_start")
    end_px = scrub("End", len(times) - 1)
    end = shot(page, "operator_replay_end")
    again_px = scrub("Home", 0)
    shot(page, "operator_replay_again")
    print(f"line arm drawn at {start_px} px (start), {end_px} px (end), {again_px} px (start again)")
    assert np.linalg.norm(end_px - start_px) > 5, "the replayed arm is drawn in the same place at both ends"
    assert np.linalg.norm(again_px - start_px) < 1.5, "scrubbing back draws the arm where it was"
    a = np.asarray(Image.open(start).convert("L").crop((0, 0, 860, 800)), dtype=float)
    b = np.asarray(Image.open(end).convert("L").crop((0, 0, 860, 800)), dtype=float)
    assert np.mean(np.abs(a - b) > 30) > 0.002, "the replayed cell looks the same at both ends"

    page.get_by_role("button", name="Back to the live cell").click(timeout=WAIT_MS)
    wait_until(lambda: studio._scene.visible, timeout_s=90, what="the live cell back")
    assert read_clock(wire.model) == (final, final), "the live clock still shows the run's final time"
    release(page)

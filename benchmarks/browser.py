"""The studio's page in Debian's chromium, driven as an operator's hands would: the browser's flags, a camera
set that waits for the browser's own report, and real mouse drags of the probe gizmo's arrows.

Shared by ``bench_studio`` and the e2e tests (``tests/e2e``), so both launch and drive the same browser.
Every position is the MuJoCo world frame (m); pixels are the page's CSS pixels (x right, y down).
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from playwright.sync_api import Page

    from web.probe_tab import ProbeTab
    from web.studio import Studio

#: Debian's chromium and the flags it needs headless on this machine (WebGL and compositing both on the
#: SwiftShader software GPU, as a browser with a GPU composites; no background network).
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
#: The same browser with software compositing (``--disable-gpu``): the page's main thread reads the WebGL
#: canvas back at every frame, so input waits behind the whole software draw (84 % of the main thread in
#: that readback here). The latency baseline, and the e2e tests' browser: with the compositor on SwiftShader,
#: a second page opened beside a drawing one once took over 60 s to load under the full suite's load.
SOFTWARE_COMPOSITING_FLAGS = [*CHROMIUM_FLAGS, "--disable-gpu"]


def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll ``predicate`` every 10 ms until true.

    Raises:
        TimeoutError: naming ``what`` when ``timeout_s`` passes first.
    """
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out waiting for {what}")
        time.sleep(0.01)


def _probe(studio: Studio) -> ProbeTab:
    assert studio.probe is not None, "Studio.start builds the probe tab"
    return studio.probe


#: The camera that sees the probe gizmo (offsets from the gizmo's origin, m, and vertical field of view):
#: far in front of the clamp with a narrow view, so the +x arrow points right, the gizmo stays left of the
#: GUI panel, and the clamp's travel with the line (−y, toward the camera) barely moves it on screen.
GIZMO_CAMERA_OFFSET_M = (0.08, -0.5, 0.18)
GIZMO_LOOK_AT_OFFSET_M = (0.02, 0.0, 0.0)
GIZMO_CAMERA_FOV_RAD = 0.25
#: Where the mouse grabs an arrow: this share of the arrow's length from the gizmo's centre (on the shaft).
GIZMO_GRAB_SHARE = 0.6


def screen_px(camera: Any, point_m: np.ndarray, size_px: tuple[float, float]) -> np.ndarray:
    """(2,) pixel (x right, y down) of world point ``point_m`` in a viser camera's view of ``size_px``.

    viser reports the camera-to-world rotation ``wxyz`` in the OpenCV convention (z forward, y down) and the
    vertical field of view ``fov`` (rad); pixels are square. Raises ValueError for a point behind the camera.
    """
    import viser.transforms as vtf

    rotation = vtf.SO3(np.asarray(camera.wxyz, dtype=float)).as_matrix()
    local = rotation.T @ (np.asarray(point_m, dtype=float) - np.asarray(camera.position, dtype=float))
    if local[2] <= 0.0:
        raise ValueError(f"point_m {point_m!r} is behind the camera")
    focal_px = size_px[1] / 2.0 / np.tan(camera.fov / 2.0)
    return np.array(
        [size_px[0] / 2.0 + focal_px * local[0] / local[2], size_px[1] / 2.0 + focal_px * local[1] / local[2]]
    )


#: Per browser: the camera poses it reported itself, newest last (server-side sets are not reports).
_CAMERA_REPORTS: weakref.WeakKeyDictionary[Any, list[tuple[np.ndarray, np.ndarray, float]]] = (
    weakref.WeakKeyDictionary()
)


def _camera_reports(client: Any) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The (look_at, position, fov) of every camera message ``client``'s browser sent since the first call."""
    if client not in _CAMERA_REPORTS:
        reports: list[tuple[np.ndarray, np.ndarray, float]] = []

        async def on_report(camera: Any) -> None:  # async: runs on the event loop as the message lands
            reports.append((camera.look_at, camera.position, camera.fov))

        client.camera.on_update(on_report)
        _CAMERA_REPORTS[client] = reports
    return _CAMERA_REPORTS[client]


def aim_camera(client: Any, look_at: np.ndarray, position: np.ndarray, fov_rad: float) -> None:
    """Set ``client``'s camera (world frame, m; vertical fov in rad) and wait until the browser itself
    reports that view.

    viser's camera setters update the server's copy at once, so reading ``client.camera`` back proves
    nothing: only a camera message from the browser after the set does (a loaded page may apply the set
    after a drag that the set then undoes). The camera is first nudged off the target so the exact set
    is always sent; the set is repeated, because a browser drops a look-at that arrives while it is still
    settling its first view.

    Raises:
        TimeoutError: the browser has not reported the view within 60 s.
    """
    reports = _camera_reports(client)
    client.camera.position = tuple(position + np.array([0.0, 0.0, 0.01]))
    since = len(reports)

    def aimed() -> bool:
        client.camera.fov = fov_rad
        client.camera.look_at = tuple(look_at)
        client.camera.position = tuple(position)
        time.sleep(1.0)
        if len(reports) == since:
            return False
        last_look_at, last_position, last_fov = reports[-1]
        return bool(
            np.allclose(last_look_at, look_at, atol=1e-4)
            and np.allclose(last_position, position, atol=1e-4)
            and np.isclose(last_fov, fov_rad, atol=1e-4)
        )

    wait_for(aimed, 60, "the browser to report the camera set")


def aim_at_gizmo(studio: Studio, client: Any) -> None:
    """Point ``client``'s camera at the probe gizmo (:func:`aim_camera`)."""
    probe = _probe(studio)
    origin = probe.gizmo.origin_m
    look_at, position = origin + np.array(GIZMO_LOOK_AT_OFFSET_M), origin + np.array(GIZMO_CAMERA_OFFSET_M)
    aim_camera(client, look_at, position, GIZMO_CAMERA_FOV_RAD)


def gizmo_arrow_px(studio: Studio, client: Any, page: Page, axis: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Where the mouse grabs the gizmo's ``axis`` ("x"/"z") arrow in ``page``: (pixel, unit screen direction of
    +axis, pixels per mm of commanded offset along it), from the camera ``client`` last reported and the 3D
    canvas's box (the gizmo draws its travel ``GIZMO_DRAWN_PER_COMMANDED`` times the commanded offset)."""
    from web.probe_gizmo import GIZMO_DRAWN_PER_COMMANDED, GIZMO_SCALE_M

    probe = _probe(studio)
    box = page.evaluate(
        "() => { const c = [...document.querySelectorAll('canvas')].sort((a, b) => b.width * b.height - a.width * "
        "a.height)[0].getBoundingClientRect(); return [c.x, c.y, c.width, c.height]; }"
    )
    corner, size = np.array(box[:2]), (float(box[2]), float(box[3]))
    unit = np.array([1.0, 0.0, 0.0]) if axis == "x" else np.array([0.0, 0.0, 1.0])
    centre = probe.gizmo.origin_m + np.asarray(probe.gizmo.controls.position, dtype=float)
    grab = centre + GIZMO_GRAB_SHARE * GIZMO_SCALE_M * unit
    grab_px = screen_px(client.camera, grab, size)
    one_mm_px = screen_px(client.camera, grab + 0.001 * GIZMO_DRAWN_PER_COMMANDED * unit, size) - grab_px
    per_mm = float(np.linalg.norm(one_mm_px))
    return corner + grab_px, one_mm_px / per_mm, per_mm


def drag_gizmo(studio: Studio, client: Any, page: Page, axis: str, offset_mm: float, *, steps: int = 10) -> None:
    """Drag the gizmo's ``axis`` arrow with the real mouse (down, ``steps`` moves, up) by ``offset_mm`` of
    travel (along the arrow's screen direction, at its pixels per mm)."""
    start, direction, per_mm = gizmo_arrow_px(studio, client, page, axis)
    page.mouse.move(*start)
    page.wait_for_timeout(200)  # hovered first, as a hand does: the gizmo highlights the arrow it will move
    page.mouse.down()
    for i in range(1, steps + 1):
        page.mouse.move(*(start + direction * per_mm * offset_mm * i / steps))
        page.wait_for_timeout(30)
    page.mouse.up()

"""The probe gizmo: viser transform controls at the line clamp that the operator drags to push the line.

The gizmo hangs under a frame at the *offset origin*: where the clamp (``left/gripper``) would be with a
zero commanded offset, i.e. the clamp's world position minus the applied line offset x_d (world frame =
paper frame, metres). The gizmo's position in that frame is the operator's target offset (x, 0, z)
drawn :data:`GIZMO_DRAWN_PER_COMMANDED` times larger (1 mm of push = 1 cm of gizmo travel: ± 3 mm at
true scale is 10-30 px at the default framing, too little for a hand), so it shows the same target as the
offset sliders and the push keys, and dragging it along an arrow sets that target; what is commanded and
recorded is the operator's offset in mm, never the drawn travel. Only the axes the case pushes are active (a case holding x moves only in z; a
case holding both axes has no gizmo); y and rotation never are. Travel is the push amplitude (± the
sliders' range) times the drawing scale. Only the control holder's browser shows it: every other browser gets a hidden
client-scoped node of the same name, which viser renders instead of the shared one (so a watcher has
nothing to drag; the GUI gate and the guard drop a crafted drag anyway).

The pure mappings (:func:`gizmo_axes`, :func:`gizmo_limits_m`, :func:`offsets_from_gizmo_mm`,
:func:`gizmo_position_m`, :func:`offset_origin_m`) carry the rules; :class:`ProbeGizmo` applies them to
one scene node. A drag reaches the studio only through ``set_offset_mm(axis, offset_mm)``; a server-side
position set never calls it back (viser runs ``on_update`` only for a browser's drag), so the gizmo and
the sliders cannot echo each other.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping
from typing import Any

import mujoco
import numpy as np
import viser

from sim.protocol import ProbeCase
from web.errors import StudioInputError
from web.scene import POSE_TOLERANCE, CellFrame

#: Scene name of the offset-origin frame; the controls are its child ``/controls``.
GIZMO_ROOT = "/probe_gizmo"
#: Body whose position is the line clamp (the left gripper holds the line).
CLAMP_BODY = "left/gripper"
#: Arrow length of the gizmo, m (world units: it scales with the view like the cell does).
GIZMO_SCALE_M = 0.05
#: Drawn gizmo travel per commanded offset (m per m): the drag is this much longer than the push it sets.
GIZMO_DRAWN_PER_COMMANDED = 10.0
#: What the drawn travel means, for the panel.
GIZMO_SCALE_TEXT = f"gizmo travel drawn {GIZMO_DRAWN_PER_COMMANDED:g}×: 1 mm of push = 1 cm of drag"
#: Axes the gizmo may ever move along: x and z of the line-centre offset (never y, never rotation).
OFFSET_AXES = ("x", "z")
_AXIS_INDEX = {"x": 0, "z": 2}
#: Nudge along the gizmo's never-active y axis that makes viser send an unchanged position again, m (drawn).
_RESEND_NUDGE_M = 1e-4


class GizmoError(StudioInputError):
    """A gizmo input outside its allowed range; ``field`` names it and ``allowed`` gives the range."""

    def __init__(self, field: str, message: str, *, allowed: str) -> None:
        super().__init__(field, f"{field}: {message} (allowed: {allowed})", allowed=allowed)


def _check_limit(limit_mm: float) -> float:
    if not math.isfinite(limit_mm) or limit_mm <= 0.0:
        raise GizmoError("limit_mm", f"{limit_mm!r} is not a positive travel", allowed="finite > 0 mm")
    return float(limit_mm)


def allowed_axes(case: ProbeCase) -> tuple[str, ...]:
    """The offset axes ``case`` pushes ("x", "z", both or none): a held axis is not the operator's."""
    return tuple(axis for axis, sign in (("x", case.dx), ("z", case.dz)) if sign != 0)


def gizmo_axes(case: ProbeCase) -> tuple[bool, bool, bool]:
    """viser's ``active_axes`` (x, y, z) for ``case``: its pushed axes, y never."""
    axes = allowed_axes(case)
    return ("x" in axes, False, "z" in axes)


def gizmo_limits_m(case: ProbeCase, limit_mm: float) -> tuple[tuple[float, float], ...]:
    """viser's ``translation_limits`` ((lo, hi) per x, y, z, drawn m): ± ``limit_mm`` of push on pushed axes
    (times :data:`GIZMO_DRAWN_PER_COMMANDED`), 0 elsewhere.

    Raises:
        GizmoError: ``limit_mm`` is not a finite positive travel.
    """
    limit_m = _check_limit(limit_mm) / 1000.0 * GIZMO_DRAWN_PER_COMMANDED
    active = gizmo_axes(case)
    return tuple((-limit_m, limit_m) if on else (0.0, 0.0) for on in active)


def offsets_from_gizmo_mm(position_m: Any, case: ProbeCase, limit_mm: float) -> dict[str, float]:
    """The target offsets (mm) a gizmo drawn at ``position_m`` (x, y, z in the origin frame, m) asks for:
    the drawn travel divided by :data:`GIZMO_DRAWN_PER_COMMANDED`.

    Only ``case``'s pushed axes are in the result (a held axis keeps whatever the sliders or keys set);
    each value is clipped to ± ``limit_mm``, so a browser that overshoots the travel gets the limit.

    Raises:
        GizmoError: ``position_m`` is not three finite numbers, or ``limit_mm`` is not a positive travel.
    """
    limit = _check_limit(limit_mm)
    position = np.asarray(position_m, dtype=float)
    if position.shape != (3,) or not np.isfinite(position).all():
        raise GizmoError("position_m", f"{position_m!r} is not three finite numbers", allowed="finite (x, y, z) in m")
    per_mm = 1000.0 / GIZMO_DRAWN_PER_COMMANDED
    return {axis: float(np.clip(position[_AXIS_INDEX[axis]] * per_mm, -limit, limit)) for axis in allowed_axes(case)}


def gizmo_position_m(target_mm: tuple[float, float]) -> tuple[float, float, float]:
    """Where the gizmo shows a target offset (x, z) in mm: (x, 0, z) in m in the origin frame, drawn
    :data:`GIZMO_DRAWN_PER_COMMANDED` times larger."""
    x_mm, z_mm = target_mm
    m_per_mm = GIZMO_DRAWN_PER_COMMANDED / 1000.0
    return (float(x_mm) * m_per_mm, 0.0, float(z_mm) * m_per_mm)


def offset_origin_m(clamp_pos_m: Any, line_offset_m: Any) -> np.ndarray:
    """(3,) where the clamp would be without the applied offset: clamp − (x_d, 0, z_d), world frame, m."""
    clamp = np.asarray(clamp_pos_m, dtype=float)
    offset = np.asarray(line_offset_m, dtype=float)
    origin: np.ndarray = clamp - np.array([offset[0], 0.0, offset[2]])
    return origin


class ProbeGizmo:
    """The transform controls of the probe tab: one shared node, shown only in the control holder's browser.

    Args:
        scene: the server's scene (shared by every browser).
        set_offset_mm: called as ``set_offset_mm(axis, offset_mm)`` for each pushed axis of a drag (the
            tab's one input path of the sliders and the gizmo).
        guarded: wraps the drag callback so only the control holder's drags run it (``context.guarded``).
        live_clients: the browsers connected now (``server.get_clients``): a per-browser hide is only ever
            written to one of them, never to a browser that closed after the caller looked.
    """

    def __init__(
        self,
        scene: viser.SceneApi,
        *,
        set_offset_mm: Callable[[str, float], None],
        guarded: Callable[[Callable[[Any], object]], Callable[[Any], None]],
        live_clients: Callable[[], Mapping[int, viser.ClientHandle]],
    ) -> None:
        self._origin = scene.add_frame(GIZMO_ROOT, show_axes=False)
        self.controls = scene.add_transform_controls(
            f"{GIZMO_ROOT}/controls",
            scale=GIZMO_SCALE_M,
            disable_rotations=True,
            active_axes=(False, False, False),
            translation_limits=((0.0, 0.0), (0.0, 0.0), (0.0, 0.0)),
            depth_test=False,
            visible=False,
        )
        self._set_offset_mm = set_offset_mm
        self._case: ProbeCase | None = None
        self._limit_mm = 1.0
        self.controls.on_update(guarded(self._dragged))
        self._clamp_body: tuple[mujoco.MjModel, int] | None = None
        self._last_origin: np.ndarray | None = None
        self._hidden: dict[int, viser.FrameHandle] = {}
        self._page_position: np.ndarray | None = None  # where the dragging page last put the gizmo, drawn m
        self._hidden_lock = threading.Lock()
        self._live_clients = live_clients

    @property
    def visible(self) -> bool:
        return bool(self.controls.visible)

    def configure(self, case: ProbeCase | None, limit_mm: float) -> None:
        """Activate ``case``'s axes with ± ``limit_mm`` travel, or hide the gizmo (``case`` None or holding both)."""
        if case is None or not allowed_axes(case):
            self._case = None
            self.controls.visible = False
            return
        active, limits = gizmo_axes(case), gizmo_limits_m(case, limit_mm)
        self._case, self._limit_mm = case, float(limit_mm)
        if tuple(self.controls.active_axes) != active:
            self.controls.active_axes = active
        if tuple(tuple(pair) for pair in self.controls.translation_limits) != limits:
            self.controls.translation_limits = limits  # type: ignore[assignment]  # viser types it as a 3-tuple
        self.controls.visible = True

    def show_only_to(self, clients: Mapping[int, viser.ClientHandle], holder: int | None) -> None:
        """Hide the gizmo in every browser of ``clients`` but the ``holder``'s (call on connect and on every
        change of holder).

        ``clients`` may be a snapshot that a browser left since: only browsers still connected (read under
        the same lock as the per-browser handles) get a hide; the handles of closed browsers are dropped.
        """
        with self._hidden_lock:
            live = self._live_clients()
            for client_id in [c for c in self._hidden if c not in live]:
                del self._hidden[client_id]  # that browser closed: its scene went with it
            for client_id, client in clients.items():
                if client_id not in live:
                    continue
                hidden = self._hidden.get(client_id)
                if client_id == holder and hidden is not None:
                    hidden.remove()
                    del self._hidden[client_id]
                elif client_id != holder and hidden is None:
                    self._hidden[client_id] = client.scene.add_frame(self.controls.name, show_axes=False, visible=False)

    def forget(self, client_id: int) -> None:
        """A browser disconnected: drop its per-browser handle (its scene went with the connection)."""
        with self._hidden_lock:
            self._hidden.pop(client_id, None)

    @property
    def hidden_for(self) -> frozenset[int]:
        """Client ids of the browsers the gizmo is hidden in."""
        with self._hidden_lock:
            return frozenset(self._hidden)

    def _dragged(self, event: viser.TransformControlsEvent) -> None:
        case = self._case
        if case is None:  # hidden: a late update of a drag that began before the gizmo was hidden
            return
        if event.phase == "end":  # at the pose of the last update, which was applied then
            if self._page_position is not None and not np.allclose(self._page_position, self.controls.position):
                self._resend_position()
            self._page_position = None
            return
        self._page_position = np.array(event.target.position, dtype=float)
        for axis, offset_mm in offsets_from_gizmo_mm(self._page_position, case, self._limit_mm).items():
            self._set_offset_mm(axis, offset_mm)

    def _resend_position(self) -> None:
        """Send the server's (clipped) position to every browser, the one that dragged included.

        During a drag viser echoes the dragging page's pose to the other browsers with a message that skips
        the dragging page and replaces, in its send buffer, the clipped position set by the drag callback:
        a page that overshot the travel would keep the overshoot. After the drag no echo follows, but
        viser drops a set that does not change the position, so it is set to a nudged value and back; the
        buffer keeps only the last set of a node's position, so browsers receive the clipped one.
        """
        position = np.array(self.controls.position, dtype=float)
        self.controls.position = position + np.array([0.0, _RESEND_NUDGE_M, 0.0])
        self.controls.position = position

    def show_target(self, target_mm: tuple[float, float]) -> None:
        """Put the gizmo at the target (no message when it is there already, e.g. after its own drag)."""
        self.controls.position = gizmo_position_m(target_mm)

    def follow(self, frame: CellFrame, model: mujoco.MjModel) -> None:
        """Display thread: keep the origin frame at the clamp's zero-offset position of ``frame``."""
        if self._clamp_body is None or self._clamp_body[0] is not model:
            self._clamp_body = (model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, CLAMP_BODY))
        body = self._clamp_body[1]
        if body < 0 or body >= len(frame.body_pos_m):  # a frame of another model than the one just loaded
            return
        origin = offset_origin_m(frame.body_pos_m[body], frame.line_offset_m)
        if self._last_origin is not None and np.allclose(origin, self._last_origin, atol=POSE_TOLERANCE):
            return
        self._last_origin = origin
        self._origin.position = origin

    @property
    def origin_m(self) -> np.ndarray:
        """(3,) the origin frame's world position, m (the gizmo's zero)."""
        return np.array(self._origin.position, dtype=float)

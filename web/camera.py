"""Camera presets of the studio: where a browser's view looks (world = paper frame, metres).

The sleeve entrance is the world origin (``sim.cell``); the line comes in from +y and moves in −y.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

#: Whole cell: both arms in view, from the +x side, slightly above.
CELL_POSITION_M = (1.6, 0.4, 0.35)
CELL_LOOK_AT_M = (0.0, 0.4, -0.15)
#: The contact zone: the sleeve and the last ~0.1 m of line, from +x and a little above; the look-at point is
#: 2 cm up the line from the mouth so that the sleeve sits in the middle of the canvas left of the panel.
CONTACT_POSITION_M = (0.17, 0.068, 0.07)
CONTACT_LOOK_AT_M = (0.0, 0.02, -0.005)


#: The probe gizmo at the line clamp: from between the clamp and the sleeve (−y), a little to +x and above, at
#: 0.15 m with viser's default field of view, so that 1 mm of commanded push (10 mm drawn) is ~25 px of drag.
GIZMO_VIEW_OFFSET_M = (0.022, -0.139, 0.05)


class CameraLike(Protocol):
    """What a preset sets: viser's ``CameraHandle`` (``client.camera``) and ``server.initial_camera``."""

    @property
    def position(self) -> object: ...
    @position.setter
    def position(self, value: tuple[float, float, float]) -> None: ...
    @property
    def look_at(self) -> object: ...
    @look_at.setter
    def look_at(self, value: tuple[float, float, float]) -> None: ...


def frame_contact(camera: CameraLike) -> None:
    """Point ``camera`` at the sleeve entrance, close enough that a 1 mm clearance reads."""
    # viser moves look_at with a new position: the position goes first.
    camera.position = CONTACT_POSITION_M
    camera.look_at = CONTACT_LOOK_AT_M


def frame_cell(camera: CameraLike) -> None:
    """Point ``camera`` at the whole cell (both arms)."""
    camera.position = CELL_POSITION_M
    camera.look_at = CELL_LOOK_AT_M


def frame_gizmo(camera: CameraLike, origin_m: Sequence[float] | np.ndarray) -> None:
    """Point ``camera`` at the probe gizmo whose origin (the clamp's zero-offset position) is ``origin_m``
    (world, m), from :data:`GIZMO_VIEW_OFFSET_M` away."""
    origin = tuple(float(v) for v in origin_m)
    if len(origin) != 3:
        raise ValueError(f"origin_m must hold 3 coordinates, got {len(origin)}")
    camera.position = (
        origin[0] + GIZMO_VIEW_OFFSET_M[0],
        origin[1] + GIZMO_VIEW_OFFSET_M[1],
        origin[2] + GIZMO_VIEW_OFFSET_M[2],
    )
    camera.look_at = origin

"""The 3D cell in viser: arms, grippers, sleeve, the bending line, the F/T arrow, the tips and two labels.

:class:`CellScene` builds one scene frame per moving MuJoCo body with that body's geoms as static
children, merged into one mesh per look (so a frame update moves a whole link), draws static world geoms
once, and each
:meth:`CellScene.update` moves the frames, the line spline (a world-space tube as thick as the line),
the force arrow at the line tip, a marker at the commanded tip and the labels. Every pose is the MuJoCo
world frame (metres); :class:`CellFrame` is the copy of the state it draws, taken by the physics thread,
and the one clock of the studio: the overlay label and the panels show its ``time_s`` and class.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
import viser

from sim.discrete_event import Decision
from web.geometry import geom_mesh_in_body, geom_rgba, merge_meshes
from web.text_rate import FRAME_TEXT_SLOTS, RateLimitedText

#: The force arrow is logarithmic so that 1 N and 60 N both read: its length is
#: ``ARROW_M_PER_DECADE * log10(1 + |F| / 1 N)`` (1 N → 0.9 cm, 10 N → 3.1 cm, 100 N → 6.0 cm).
ARROW_M_PER_DECADE = 0.03
#: Longest drawn force arrow, m (|F| ≈ 1 kN).
ARROW_MAX_M = 0.09
#: What the arrow's length means, for the panels.
ARROW_SCALE_TEXT = "force arrow: 3 cm per decade of |F| (1 N → 0.9 cm, 10 N → 3.1 cm, 100 N → 6 cm)"
#: Opacity of sleeve geoms so that the tip stays visible inside.
SLEEVE_OPACITY = 0.35
#: A body pose change below this (m, and quaternion components ≈ rad/2) is not sent: the servo jitter
#: of the arms would otherwise cost one message per body per frame for invisible motion.
POSE_TOLERANCE = 1e-4
#: Geoms hidden by MuJoCo convention (groups 3..5 are collision/debug in most models).
_VISIBLE_GROUPS = 3
#: Which faces of a mesh are drawn (viser's ``side``): a see-through sleeve shows its inner walls too.
_Side = Literal["front", "double"]


@dataclass(frozen=True)
class CellFrame:
    """One drawable state of the cell (world frame, metres; wrench in the paper frame).

    Attributes:
        body_pos_m: (nbody, 3) body positions ``data.xpos``.
        body_quat: (nbody, 4) body orientations ``data.xquat`` (w, x, y, z).
        line_vertices_m: (N, 3) flex vertices of the line.
        wrench: (6,) Fx, Fy, Fz [N], Mx, My, Mz [N·m] as sensed.
        insertion_depth_m: tip depth inside the sleeve along its axis (< 0 outside).
        sleeve_length_m: sleeve length, so the tip-to-end distance is ``sleeve_length_m - depth``.
        contact_label: text of the current contact class (case label while probing, LVQ class while inserting).
        time_s: simulated time of this frame, s (``Observation.time_s``: since the end of settling).
        tip_pos_m: (3,) line tip in the sleeve-entrance frame (y the sleeve axis out of the mouth), m.
        line_offset_m: (3,) x_d applied to the line reference, m (zeros when nothing commands it).
        commanded_tip_m: (3,) where the reference puts an undeflected tip, sleeve-entrance frame, m: the tip
            where the task started plus x_d in x and z, at the actual tip's depth.
        sleeve_roll_rad: measured sleeve roll about x, rad.
        decision: the last discrete-event decision of a run (None outside runs and before the first).
    """

    body_pos_m: np.ndarray
    body_quat: np.ndarray
    line_vertices_m: np.ndarray
    wrench: np.ndarray
    insertion_depth_m: float
    sleeve_length_m: float
    contact_label: str
    time_s: float
    tip_pos_m: np.ndarray
    line_offset_m: np.ndarray
    commanded_tip_m: np.ndarray
    sleeve_roll_rad: float = 0.0
    decision: Decision | None = None

    @classmethod
    def capture(
        cls,
        data: mujoco.MjData,
        line_vertices_m: np.ndarray,
        wrench: np.ndarray,
        *,
        insertion_depth_m: float,
        sleeve_length_m: float,
        contact_label: str,
        time_s: float,
        tip_pos_m: np.ndarray,
        line_offset_m: np.ndarray,
        commanded_tip_m: np.ndarray,
        sleeve_roll_rad: float = 0.0,
        decision: Decision | None = None,
    ) -> CellFrame:
        """Copy what is drawn out of ``data`` (the physics thread keeps mutating it)."""
        return cls(
            data.xpos.copy(),
            data.xquat.copy(),
            np.array(line_vertices_m, dtype=float),
            np.array(wrench, dtype=float),
            float(insertion_depth_m),
            float(sleeve_length_m),
            contact_label,
            float(time_s),
            np.array(tip_pos_m, dtype=float),
            np.array(line_offset_m, dtype=float),
            np.array(commanded_tip_m, dtype=float),
            float(sleeve_roll_rad),
            decision,
        )


def arrow_vector_m(force_N: np.ndarray) -> np.ndarray:
    """(3,) drawn arrow for force ``force_N`` (N): along the force, :data:`ARROW_M_PER_DECADE` per decade."""
    force = np.asarray(force_N, dtype=float)[:3]
    magnitude = float(np.linalg.norm(force))
    if not np.isfinite(magnitude) or magnitude <= 0.0:
        return np.zeros(3)
    length = min(ARROW_M_PER_DECADE * float(np.log10(1.0 + magnitude)), ARROW_MAX_M)
    return force / magnitude * length


def overlay_text(frame: CellFrame) -> str:
    """The overlay label at the tip: distance to the sleeve end, |F|, time and class, from ``frame`` only."""
    remaining_mm = (frame.sleeve_length_m - frame.insertion_depth_m) * 1e3
    return (
        f"tip → sleeve end: {remaining_mm:.1f} mm   |F| = {np.linalg.norm(frame.wrench[:3]):.1f} N   "
        f"t = {frame.time_s:.2f} s"
    )


def entrance_to_world(point_m: np.ndarray, sleeve_roll_rad: float) -> np.ndarray:
    """A point of the rolled sleeve-entrance frame in world coordinates (roll about x at the origin), m."""
    c, s = np.cos(sleeve_roll_rad), np.sin(sleeve_roll_rad)
    x, y, z = np.asarray(point_m, dtype=float)
    return np.array([x, c * y - s * z, s * y + c * z])


def _is_sleeve(model: mujoco.MjModel, geom_id: int) -> bool:
    body = int(model.geom_bodyid[geom_id])
    names = (
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom_id) or "",
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or "",
    )
    return any("sleeve" in name.lower() for name in names)


def _line_end_near(vertices: np.ndarray, target: np.ndarray) -> int:
    """Index of the line end (first or last vertex) nearer to ``target``: that end is the tip."""
    return 0 if np.linalg.norm(vertices[0] - target) < np.linalg.norm(vertices[-1] - target) else len(vertices) - 1


class CellScene:
    """Scene nodes for one MjModel under ``root`` (e.g. ``/cell``).

    ``text_rate_hz`` limits how often the two labels' text is sent (:class:`web.text_rate.RateLimitedText`;
    the live cell, drawn every frame); None sends it with every update (a replay, moved one scrub at a time).
    """

    def __init__(
        self,
        scene: viser.SceneApi,
        model: mujoco.MjModel,
        *,
        line_radius_m: float | None = None,
        root: str = "/cell",
        text_rate_hz: float | None = None,
    ) -> None:
        if line_radius_m is None:
            line_radius_m = float(model.flex_radius[0]) if model.nflex else 0.005
        self._scene = scene
        self._root = root
        self._line_radius_m = line_radius_m
        self._frames: dict[int, viser.FrameHandle] = {}
        self._last_pose: dict[int, np.ndarray] = {}
        self._sleeve_bodies: list[int] = []
        self.model = model
        self._root_handle = scene.add_frame(root, show_axes=False)
        self._build_geoms(model)
        self._line = scene.add_spline_catmull_rom(
            f"{root}/line",
            points=np.zeros((2, 3)),
            thickness=2.0 * line_radius_m,
            thickness_units="world",
            color=(30, 30, 30),
            segments=96,
        )
        self._arrow = scene.add_arrows(
            f"{root}/force",
            points=np.zeros((1, 2, 3)),
            colors=(230, 60, 30),
            shaft_radius=0.003,
            head_radius=0.007,
            head_length=0.012,
        )
        self._distance = scene.add_label(
            f"{root}/distance", "tip → sleeve end: —", position=(0.0, 0.0, 0.0), anchor="bottom-right"
        )
        self._contact = scene.add_label(f"{root}/contact", "contact: —", position=(0.0, 0.0, 0.0), anchor="top-right")
        self._distance_text = self._label_text(self._distance, text_rate_hz)
        self._contact_text = self._label_text(self._contact, text_rate_hz)
        self._commanded = scene.add_icosphere(
            f"{root}/commanded_tip", radius=0.6 * line_radius_m, color=(40, 160, 60), opacity=0.6
        )

    @staticmethod
    def _label_text(label: viser.LabelHandle, rate_hz: float | None) -> RateLimitedText:
        def show(text: str) -> None:
            label.text = text

        return RateLimitedText(show, rate_hz=rate_hz, slots=FRAME_TEXT_SLOTS)

    def _build_geoms(self, model: mujoco.MjModel) -> None:
        """One mesh per body and look (colour, opacity, sides): the geoms of a body that look alike are
        merged in the body's frame, so the sleeve's staves are one draw call instead of one each (a software
        renderer pays per draw and per overdrawn pixel)."""
        parts: dict[tuple[int, tuple[int, int, int], float | None, _Side], list[tuple[np.ndarray, np.ndarray]]] = {}
        for geom_id in range(model.ngeom):
            if int(model.geom_group[geom_id]) >= _VISIBLE_GROUPS:
                continue
            rgba = geom_rgba(model, geom_id)
            if rgba[3] <= 0.0:
                continue
            if int(model.geom_type[geom_id]) == mujoco.mjtGeom.mjGEOM_PLANE:
                self._scene.add_grid(
                    f"{self._root}/floor{geom_id}",
                    width=2.0,
                    height=2.0,
                    cell_size=0.1,
                    position=tuple(model.geom_pos[geom_id]),
                    wxyz=tuple(model.geom_quat[geom_id]),
                )
                continue
            mesh = geom_mesh_in_body(model, geom_id)
            if mesh is None:
                continue
            body = int(model.geom_bodyid[geom_id])
            sleeve = _is_sleeve(model, geom_id)
            if sleeve and body not in self._sleeve_bodies:
                self._sleeve_bodies.append(body)
            colour = (int(rgba[0] * 255), int(rgba[1] * 255), int(rgba[2] * 255))
            opacity = SLEEVE_OPACITY if sleeve else (float(rgba[3]) if rgba[3] < 1.0 else None)
            side: _Side = "double" if sleeve else "front"
            parts.setdefault((body, colour, opacity, side), []).append(mesh)
        for index, ((body, colour, opacity, side), meshes) in enumerate(parts.items()):
            parent = self._root if body == 0 else self._body_frame(body)
            vertices, faces = merge_meshes(meshes)
            self._scene.add_mesh_simple(
                f"{parent}/m{index}",
                vertices,
                faces,
                color=colour,
                opacity=opacity,
                side=side,
                cast_shadow=False,
                receive_shadow=False,
            )

    def _body_frame(self, body: int) -> str:
        name = f"{self._root}/b{body}"
        if body not in self._frames:
            self._frames[body] = self._scene.add_frame(name, show_axes=False)
        return name

    @property
    def visible(self) -> bool:
        return bool(self._root_handle.visible)

    @visible.setter
    def visible(self, value: bool) -> None:
        self._root_handle.visible = bool(value)

    def remove(self) -> None:
        """Delete every node of this cell (before drawing a cell of another model)."""
        self._root_handle.remove()

    def update(self, frame: CellFrame) -> None:
        """Move everything to ``frame``; bodies that did not move send nothing."""
        for body, handle in self._frames.items():
            pose = np.concatenate([frame.body_pos_m[body], frame.body_quat[body]])
            last = self._last_pose.get(body)
            if last is not None and np.allclose(last, pose, atol=POSE_TOLERANCE):
                continue
            self._last_pose[body] = pose
            handle.position = pose[:3]
            handle.wxyz = pose[3:]
        vertices = frame.line_vertices_m
        if len(vertices) >= 2:
            self._line.points = vertices.astype(np.float32)
            sleeve_pos = frame.body_pos_m[self._sleeve_bodies[0]] if self._sleeve_bodies else vertices[-1]
            tip = vertices[_line_end_near(vertices, sleeve_pos)]
        else:
            tip = np.zeros(3)
        self._arrow.points = np.stack([tip, tip + arrow_vector_m(frame.wrench)])[None].astype(np.float32)
        self._commanded.position = entrance_to_world(frame.commanded_tip_m, frame.sleeve_roll_rad)
        self._distance_text.offer(overlay_text(frame), frame=frame)
        # Right-anchored above and below the tip: the text runs over the sleeve, not under the panel.
        self._distance.position = tip + np.array([0.0, 0.0, 0.02])
        self._contact_text.offer(f"contact: {frame.contact_label}", frame=frame)
        self._contact.position = tip + np.array([0.0, 0.0, -0.02])

"""Reference trajectory of the insertion (paper Fig. 10) and the discrete-event modification (Fig. 5).

The line arm's control point (the clamp) follows ``x_c = x_r + x_d``:

* ``x_r``: starts where the line tip touches the sleeve entrance and moves in −y at the insertion speed
  (0.01 m/s) while the command says ``advance``; it holds while ``advance`` is False.
* ``x_d``: the discrete-event controller's offset (paper frame, m). Each component is limited to
  ±``max_offset_m`` and slewed at ``max_offset_rate_m_s`` so that a jump in the command is a smooth
  hydraulic motion, not an impulse.

The sleeve arm holds its pose; its roll reference slews towards the commanded absolute roll at
``max_roll_rate_rad_s`` within ±``max_roll_rad``.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _frozen(values: tuple[float, ...]) -> np.ndarray:
    """A read-only array of ``values``: :attr:`ReferenceTrajectory.offset` is replaced, never written, so that
    observations can share it instead of copying it every step."""
    array = np.array(values)
    array.flags.writeable = False
    return array


class ReferenceTrajectory:
    """Stateful reference of both arms, advanced once per control period ``timestep_s``.

    :attr:`offset` is the applied x_d, (3,) m, a read-only array replaced whenever it changes.
    """

    def __init__(
        self,
        timestep_s: float,
        speed_m_s: float,
        max_offset_m: float,
        max_offset_rate_m_s: float,
        max_roll_rad: float,
        max_roll_rate_rad_s: float,
        position: np.ndarray | None = None,
    ) -> None:
        """``position``: the (3,) array :attr:`position` is written into (default: a new one), e.g. a
        controller's target row, so that the reference reaches it without a copy per step."""
        self.timestep_s = timestep_s
        self.speed_m_s = speed_m_s
        self.max_offset_m = max_offset_m
        self._offset_step = max_offset_rate_m_s * timestep_s
        self.max_roll_rad = max_roll_rad
        self._roll_step = max_roll_rate_rad_s * timestep_s
        self.start = np.zeros(3)
        self.travel_m = 0.0
        self.offset = _frozen((0.0, 0.0, 0.0))
        self.roll_rad = 0.0
        self.position = np.zeros(3) if position is None else position
        self._position_stale = True

    def reset(self, start: np.ndarray, roll_rad: float) -> None:
        """Begin at clamp position ``start`` (m, world) with sleeve roll ``roll_rad``, no offset."""
        self.start[:] = start
        self.travel_m = 0.0
        self.offset = _frozen((0.0, 0.0, 0.0))
        self.roll_rad = float(roll_rad)
        self.position[:] = start
        self._start_xyz = tuple(self.start.tolist())
        self._offset_xyz: tuple[float, ...] = (0.0, 0.0, 0.0)
        # The x_d command (a tuple) the offset has fully slewed to, if any.
        self._reached_goal: tuple[float, ...] | None = None
        self._position_stale = True  # the first step writes the whole position (others may have written it)

    def step(self, line_offset_m: tuple[float, float, float], roll_rad: float, advance: bool) -> None:
        """Advance one period with the commanded ``x_d`` (m), absolute roll (rad) and advance flag."""
        # Plain floats: three components are cheaper in Python than through numpy's small-array overhead.
        # The offset is mirrored in ``_offset_xyz`` so that the array is only written when it changes.
        if advance:
            self.travel_m += self.speed_m_s * self.timestep_s
        # Once the offset has reached a command it stays put while that command is repeated (the usual case),
        # so the slew is only evaluated when the command differs from the one reached (tuples only: other
        # sequences, e.g. arrays, do not compare as one bool).
        offset = self._offset_xyz
        rewrite = self._position_stale
        if not (type(line_offset_m) is tuple and line_offset_m == self._reached_goal):
            # Per component, unrolled (a loop over three costs more than its maths): clip the command to
            # ±lim, then move at most one slew step towards it.
            lim, step = self.max_offset_m, self._offset_step
            (cx, cy, cz), (x, y, z) = line_offset_m, offset
            gx, gy, gz = min(max(float(cx), -lim), lim), min(max(float(cy), -lim), lim), min(max(float(cz), -lim), lim)
            if gx != x:
                x += min(max(gx - x, -step), step)
            if gy != y:
                y += min(max(gy - y, -step), step)
            if gz != z:
                z += min(max(gz - z, -step), step)
            offset = (x, y, z)
            if offset != self._offset_xyz:
                self._offset_xyz = offset
                self.offset = _frozen(offset)
                rewrite = True
            reached = x == gx and y == gy and z == gz
            self._reached_goal = tuple(line_offset_m) if reached else None
        # x_r + x_d, x_r moving in −y. Only what changed is written: x and z move with the offset alone.
        if rewrite:
            self._position_stale = False
            (sx, sy, sz), (ox, oy, oz) = self._start_xyz, offset
            self.position[:] = (sx + ox, (sy + oy) - self.travel_m, sz + oz)
        elif advance:
            self.position[1] = (self._start_xyz[1] + offset[1]) - self.travel_m
        target = min(max(float(roll_rad), -self.max_roll_rad), self.max_roll_rad)
        self.roll_rad += min(max(target - self.roll_rad, -self._roll_step), self._roll_step)

    def snapshot(self) -> dict[str, Any]:
        """Everything :meth:`step` reads between calls, for :meth:`restore`; :attr:`position` is not in it (it
        may be another object's array, e.g. a controller target, whose owner restores it)."""
        return {
            name: value.copy() if isinstance(value, np.ndarray) else value
            for name, value in vars(self).items()
            if name != "position"
        }

    def restore(self, snapshot: dict[str, Any]) -> None:
        """Return to a :meth:`snapshot` of this reference (its arrays copied, so the snapshot can be reused)."""
        vars(self).update(
            {name: value.copy() if isinstance(value, np.ndarray) else value for name, value in snapshot.items()}
        )
        self.offset.flags.writeable = False

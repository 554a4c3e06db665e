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

import numpy as np


class ReferenceTrajectory:
    """Stateful reference of both arms, advanced once per control period ``timestep_s``."""

    def __init__(self, timestep_s: float, speed_m_s: float, max_offset_m: float, max_offset_rate_m_s: float,
                 max_roll_rad: float, max_roll_rate_rad_s: float) -> None:
        self.timestep_s = timestep_s
        self.speed_m_s = speed_m_s
        self.max_offset_m = max_offset_m
        self._offset_step = max_offset_rate_m_s * timestep_s
        self.max_roll_rad = max_roll_rad
        self._roll_step = max_roll_rate_rad_s * timestep_s
        self.start = np.zeros(3)
        self.travel_m = 0.0
        self.offset = np.zeros(3)
        self.roll_rad = 0.0
        self.position = np.zeros(3)

    def reset(self, start: np.ndarray, roll_rad: float) -> None:
        """Begin at clamp position ``start`` (m, world) with sleeve roll ``roll_rad``, no offset."""
        self.start[:] = start
        self.travel_m = 0.0
        self.offset[:] = 0.0
        self.roll_rad = float(roll_rad)
        self.position[:] = start

    def step(self, line_offset_m: tuple[float, float, float], roll_rad: float, advance: bool) -> None:
        """Advance one period with the commanded ``x_d`` (m), absolute roll (rad) and advance flag."""
        # Plain floats: three components are cheaper in Python than through numpy's small-array overhead.
        if advance:
            self.travel_m += self.speed_m_s * self.timestep_s
        lim, step = self.max_offset_m, self._offset_step
        offset, position, start = self.offset, self.position, self.start
        for i in range(3):
            goal = min(max(float(line_offset_m[i]), -lim), lim)
            current = float(offset[i])
            current += min(max(goal - current, -step), step)
            offset[i] = current
            position[i] = start[i] + current
        position[1] -= self.travel_m
        target = min(max(float(roll_rad), -self.max_roll_rad), self.max_roll_rad)
        self.roll_rad += min(max(target - self.roll_rad, -self._roll_step), self._roll_step)

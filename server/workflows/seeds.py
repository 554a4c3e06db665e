"""Seeds of repeated insertions: their range, and the starting pose each one gives.

Seed 0 starts at the exact condition, seed s > 0 from a pose jittered around it. Seeds then vary the
start pose around each condition, not only the sensor noise, so a success rate over seeds measures
robustness near the condition rather than repeating one deterministic run. The pose of (condition index
``ci``, seed ``s``) is drawn from ``numpy.random.default_rng([key, ci, s])``: the same pose for every row
of one experiment (a paired comparison), and reproducible anywhere.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sim.conditions import CONDITION_LIMITS, InitialCondition

#: Largest seed accepted anywhere (seeds are stored as 32-bit integers).
MAX_SEED = 2**31 - 1
#: Episode seed of seed index s in the jittered-start experiments (``liveline paper`` and ``liveline sweep``).
EPISODE_SEED_BASE = 1000


def jitter_condition(
    condition: InitialCondition, rng: np.random.Generator, *, offset_mm: float, roll_deg: float
) -> InitialCondition:
    """``condition`` moved by uniform noise (±``offset_mm`` in x and z, ±``roll_deg``), clipped to the limits."""

    def moved(value: float, spread: float, limit: float) -> float:
        return float(np.clip(value + rng.uniform(-spread, spread), -limit, limit))

    return InitialCondition(
        x_offset_mm=moved(condition.x_offset_mm, offset_mm, CONDITION_LIMITS["x_offset_mm"]),
        z_offset_mm=moved(condition.z_offset_mm, offset_mm, CONDITION_LIMITS["z_offset_mm"]),
        sleeve_roll_deg=moved(condition.sleeve_roll_deg, roll_deg, CONDITION_LIMITS["sleeve_roll_deg"]),
    )


def start_pose(
    condition: InitialCondition, *, key: int, condition_index: int, seed: int, offset_mm: float, roll_deg: float
) -> InitialCondition:
    """The start pose of seed ``seed`` at the ``condition_index``-th condition of an experiment keyed ``key``.

    Seed 0, and every seed when both spreads are 0, starts from ``condition`` itself (unchanged object).
    """
    if seed == 0 or (offset_mm == 0 and roll_deg == 0):
        return condition
    rng = np.random.default_rng([key, condition_index, seed])
    return jitter_condition(condition, rng, offset_mm=offset_mm, roll_deg=roll_deg)


def start_poses(
    conditions: Sequence[InitialCondition], seeds: Sequence[int], *, key: int, offset_mm: float, roll_deg: float
) -> list[list[InitialCondition]]:
    """``[[start_pose(conditions[ci], seed=s, ...) for s in seeds] for ci in ...]``."""
    return [
        [
            start_pose(condition, key=key, condition_index=ci, seed=s, offset_mm=offset_mm, roll_deg=roll_deg)
            for s in seeds
        ]
        for ci, condition in enumerate(conditions)
    ]

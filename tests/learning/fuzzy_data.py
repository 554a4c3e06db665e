"""Synthetic "measured" probe data for the fuzzy tests and benchmark (no MuJoCo run needed).

Each class k = (Dx, Dz, Dφ) gets the sign pattern a human probe produces (paper Fig. 7/8): lateral
forces follow the push direction (Fx ∝ Dx, Fz ∝ Dz plus a little of the roll), the axial friction Fy is
always negative and grows with the lateral load, Mx carries the sleeve roll Dφ (plus the lever of Fz),
Mz carries the lever of Fx. Per sample: a log-normal load magnitude (slow drift within a recording),
10 % jitter of every pattern coefficient, additive sensor noise, and a few low-load transient samples
(approach/release) whose direction is noise dominated.
"""

from __future__ import annotations

import numpy as np

from learning.classes import CLASSES, motion_of

#: Lever between the F/T sensor and the contact, m (moments ≈ lever × force).
LEVER_M = 0.08


def class_pattern(label: int) -> np.ndarray:
    """Noise-free (Fx, Fy, Fz, Mx, Mz) per unit load magnitude of class ``label``."""
    dx, dz, dphi = motion_of(label)
    lateral = (abs(dx) + abs(dz)) / 2
    return np.array(
        [
            0.8 * dx,
            -(0.5 + 0.3 * lateral),
            0.8 * dz + 0.2 * dphi,
            LEVER_M * (0.5 * dz + 0.7 * dphi),
            LEVER_M * (-0.8 * dx),
        ]
    )


def synthetic_probe(
    n_per_class: int,
    *,
    magnitude_N: float = 5.0,
    rng: int | np.random.Generator,
    transient_share: float = 0.03,
    noise_N: float = 0.15,
) -> tuple[np.ndarray, np.ndarray]:
    """Features X (18·n, 5) [N, N·m] and labels y (18·n,) of a synthetic 18-case probe of one line."""
    rng = np.random.default_rng(rng)
    rows, labels = [], []
    for k in CLASSES:
        drift = np.exp(0.25 * np.cumsum(rng.normal(0.0, 0.15, n_per_class)) / np.sqrt(n_per_class))
        load = magnitude_N * np.exp(rng.normal(0.0, 0.2)) * drift * np.exp(rng.normal(0.0, 0.15, n_per_class))
        transient = rng.random(n_per_class) < transient_share
        load[transient] *= 0.05
        pattern = class_pattern(k) * (1.0 + 0.1 * rng.standard_normal((n_per_class, 5)))
        noise = rng.normal(0.0, noise_N, (n_per_class, 5)) * np.array([1, 1, 1, LEVER_M, LEVER_M])
        rows.append(load[:, None] * pattern + noise)
        labels.append(np.full(n_per_class, k, dtype=np.int64))
    return np.concatenate(rows), np.concatenate(labels)

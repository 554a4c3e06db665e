"""The contact-state class codec: classes 1..18 ↔ motions (Dx, Dz, Dφ).

A class is the combination of the line-centre motion in x and z (minus, zero or plus) and the sleeve
roll sign (plus or minus), paper Fig. 7. The numbering is

    class = 1 + 6·i_x + 2·i_z + i_φ,   i_x, i_z ∈ {0: −, 1: 0, 2: +},   i_φ ∈ {0: +, 1: −}

=====  ====  ====  ====     =====  ====  ====  ====     =====  ====  ====  ====
class   Dx    Dz    Dφ      class   Dx    Dz    Dφ      class   Dx    Dz    Dφ
=====  ====  ====  ====     =====  ====  ====  ====     =====  ====  ====  ====
  1     −     −     +         7     0     −     +        13     +     −     +
  2     −     −     −         8     0     −     −        14     +     −     −
  3     −     0     +         9     0     0     +        15     +     0     +
  4     −     0     −        10     0     0     −        16     +     0     −
  5     −     +     +        11     0     +     +        17     +     +     +
  6     −     +     −        12     0     +     −        18     +     +     −
=====  ====  ====  ====     =====  ====  ====  ====     =====  ====  ====  ====

Signs are ``-1, 0, +1`` integers; Dφ is ``+1`` or ``-1`` only.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from learning.errors import InvalidInputError

N_CLASSES = 18
CLASSES: tuple[int, ...] = tuple(range(1, N_CLASSES + 1))
_SIGNS_XZ = (-1, 0, 1)
_SIGNS_PHI = (1, -1)


class Motion(NamedTuple):
    """Signs of a contact state: line-centre motion in x and z, and sleeve roll sign."""

    dx: int
    dz: int
    dphi: int

    def describe(self) -> str:
        """Operator instruction, e.g. ``"push +x, hold z, sleeve roll −"``."""
        word = {-1: "push −{}", 0: "hold {}", 1: "push +{}"}
        roll = "+" if self.dphi > 0 else "−"
        return f"{word[self.dx].format('x')}, {word[self.dz].format('z')}, sleeve roll {roll}"


def class_of(dx: int, dz: int, dphi: int) -> int:
    """Class number 1..18 of the motion signs (see the module table)."""
    if dx not in _SIGNS_XZ:
        raise InvalidInputError("dx", f"{dx!r} is not a sign", allowed="-1, 0, 1")
    if dz not in _SIGNS_XZ:
        raise InvalidInputError("dz", f"{dz!r} is not a sign", allowed="-1, 0, 1")
    if dphi not in _SIGNS_PHI:
        raise InvalidInputError("dphi", f"{dphi!r} is not a roll sign", allowed="-1, 1")
    return 1 + 6 * _SIGNS_XZ.index(dx) + 2 * _SIGNS_XZ.index(dz) + _SIGNS_PHI.index(dphi)


def motion_of(label: int) -> Motion:
    """Motion signs (Dx, Dz, Dφ) of class ``label`` (1..18)."""
    if isinstance(label, bool) or not isinstance(label, (int, np.integer)) or not 1 <= label <= N_CLASSES:
        raise InvalidInputError("class", f"{label!r} is not a class", allowed="integers 1..18")
    index = int(label) - 1
    return Motion(_SIGNS_XZ[index // 6], _SIGNS_XZ[(index // 2) % 3], _SIGNS_PHI[index % 2])


#: ``MOTIONS[k - 1]`` is the (dx, dz, dphi) array of class k; shape (18, 3), int8.
MOTIONS = np.array([motion_of(k) for k in CLASSES], dtype=np.int8)


def validate_labels(y: np.ndarray, *, field: str = "y") -> np.ndarray:
    """Return ``y`` as an int64 vector of classes 1..18, or raise naming ``field``."""
    arr = np.asarray(y)
    if arr.ndim != 1:
        raise InvalidInputError(field, f"must be one-dimensional, got shape {arr.shape}")
    if arr.dtype == np.bool_ or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise InvalidInputError(field, f"labels must be integers, got dtype {arr.dtype}", allowed="integers 1..18")
    if arr.size and np.issubdtype(arr.dtype, np.floating):
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            raise InvalidInputError(field, "labels must be whole numbers", allowed="integers 1..18")
    arr = arr.astype(np.int64)
    if arr.size and (arr.min() < 1 or arr.max() > N_CLASSES):
        bad = arr[(arr < 1) | (arr > N_CLASSES)][0]
        raise InvalidInputError(field, f"label {bad} is not a class", allowed="integers 1..18")
    return arr

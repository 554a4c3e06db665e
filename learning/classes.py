"""The contact-state classes of :mod:`learning`: the codec of :mod:`sim.contact_state`, and label validation.

The codec (``class_of``, ``motion_of``, ``CLASSES``, ``MOTIONS``) is defined once in the kernel
:mod:`sim.contact_state`, shared with the simulation; its errors are ``sim.errors.InvalidParameterError``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from learning.errors import InvalidInputError
from sim.contact_state import CLASSES, MOTIONS, N_CLASSES, Motion, class_of, motion_of

__all__ = ["CLASSES", "MOTIONS", "N_CLASSES", "Motion", "class_of", "motion_of", "validate_labels"]


def validate_labels(y: npt.ArrayLike, *, field: str = "y") -> npt.NDArray[np.int64]:
    """Return ``y`` as an int64 vector of classes 1..18, or raise :class:`InvalidInputError` naming ``field``."""
    arr = np.asarray(y)
    if arr.ndim != 1:
        raise InvalidInputError(field, f"must be one-dimensional, got shape {arr.shape}")
    if arr.dtype == np.bool_ or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise InvalidInputError(field, f"labels must be integers, got dtype {arr.dtype}", allowed="integers 1..18")
    is_float = np.issubdtype(arr.dtype, np.floating)
    if arr.size and is_float and not (np.all(np.isfinite(arr)) and np.all(arr == np.round(arr))):
        raise InvalidInputError(field, "labels must be whole numbers", allowed="integers 1..18")
    arr = arr.astype(np.int64)
    if arr.size and (arr.min() < 1 or arr.max() > N_CLASSES):
        bad = arr[(arr < 1) | (arr > N_CLASSES)][0]
        raise InvalidInputError(field, f"label {bad} is not a class", allowed="integers 1..18")
    return arr

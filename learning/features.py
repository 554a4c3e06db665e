"""Feature samples from the 1 kHz force/torque stream (paper Section 3.3), as :mod:`learning` names them.

The features (Fx, Fy, Fz [N], Mx, Mz [N·m]), the window tiling, the window means and the online window
are defined once in the kernel :mod:`sim.contact_state` (its module docstring states the tiling); this
module re-exports them under the names :mod:`learning` uses. Errors are ``sim.errors.InvalidParameterError``.
"""

from __future__ import annotations

from sim.contact_state import (
    FEATURE_COLUMNS,
    FEATURE_NAMES,
    N_FEATURES,
    StreamingWindow,
    select_features,
    window_bounds,
    window_features,
)

__all__ = [
    "FEATURE_COLUMNS",
    "FEATURE_NAMES",
    "N_FEATURES",
    "StreamingWindow",
    "select_features",
    "window_bounds",
    "window_features",
]

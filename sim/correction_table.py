"""The correction table of the discrete-event controller: class → increment of x_d and of the sleeve roll.

Row k is the increment (Δx_d mm, Δz_d mm, Δroll deg, paper frame) applied at one discrete event when the
contact is recognised as class k. The plain table moves opposite to the class's motion signs::

    Δx_d = −Dx · step_x_mm,   Δz_d = −Dz · step_z_mm,   Δroll = −Dφ · step_roll_deg

Errors are :class:`sim.errors.InvalidParameterError`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.contact_state import MOTIONS, N_CLASSES, check_label
from sim.errors import InvalidParameterError


@dataclass(frozen=True)
class CorrectionTable:
    """Class → increment (Δx_d mm, Δz_d mm, Δroll deg) applied at one discrete event.

    ``rows[k - 1]`` is the increment of class k; 18 rows, paper frame, x lateral, z vertical, roll about x.
    """

    rows: tuple[tuple[float, float, float], ...]

    def __post_init__(self) -> None:
        rows = tuple(tuple(float(v) for v in row) for row in self.rows)
        if len(rows) != N_CLASSES or any(len(r) != 3 for r in rows):
            raise InvalidParameterError(
                "rows", f"need {N_CLASSES} rows of (dx_mm, dz_mm, droll_deg)", allowed="18 × 3 finite numbers"
            )
        if not all(math.isfinite(v) and abs(v) <= 5.0 for r in rows for v in r):
            raise InvalidParameterError(
                "rows", "an increment is not finite or exceeds 5 mm / 5° per event", allowed="finite, |value| <= 5"
            )
        object.__setattr__(self, "rows", rows)

    @classmethod
    def restoring(
        cls, *, step_x_mm: float = 0.5, step_z_mm: float = 0.3, step_roll_deg: float = 0.1
    ) -> CorrectionTable:
        """The default table: move opposite to the recognised class (module docstring).

        Steps in mm (x, z) and degrees (roll) per event; ``docs/FINDINGS.md`` says how the defaults were chosen.
        """
        steps = np.array([step_x_mm, step_z_mm, step_roll_deg], dtype=float)
        return cls(rows=tuple(tuple(row) for row in (-MOTIONS * steps).tolist()))

    @classmethod
    def from_confusion(
        cls, confusion: np.ndarray, *, step_x_mm: float = 0.5, step_z_mm: float = 0.3, step_roll_deg: float = 0.1
    ) -> CorrectionTable:
        """The restoring correction in expectation over what the classifier confuses.

        ``confusion`` is an (18, 18) count matrix, rows = true class, columns = predicted (a validation
        confusion of the classifier). Row k of the table is ``−steps ⊙ Σ_j P(true j | predicted k)·signs(j)``
        with ``P(true j | predicted k) = C[j, k] / Σ_i C[i, k]``: an axis the classifier gets right for
        class k keeps its full step, an axis it confuses (the sleeve-roll sign, typically) is corrected
        only by the net evidence. A class never predicted keeps its plain restoring row.
        """
        counts = np.asarray(confusion, dtype=float)
        if counts.shape != (N_CLASSES, N_CLASSES) or not np.all(np.isfinite(counts)) or np.any(counts < 0):
            raise InvalidParameterError(
                "confusion",
                f"needs an (18, 18) matrix of counts, got {counts.shape}",
                allowed="finite counts >= 0, rows = true class",
            )
        steps = np.array([step_x_mm, step_z_mm, step_roll_deg], dtype=float)
        signs = MOTIONS.astype(float)
        totals = counts.sum(axis=0)
        expected = np.where(totals[:, None] > 0, counts.T @ signs / np.maximum(totals, 1e-12)[:, None], signs)
        return cls(rows=tuple(tuple(row) for row in (-expected * steps).tolist()))

    def increment(self, label: int) -> tuple[float, float, float]:
        """(Δx_d m, Δz_d m, Δroll rad) of class ``label``."""
        dx_mm, dz_mm, droll_deg = self.rows[check_label(label) - 1]
        return dx_mm / 1000.0, dz_mm / 1000.0, math.radians(droll_deg)

    def to_dict(self) -> dict[str, Any]:
        return {"rows": [list(r) for r in self.rows]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CorrectionTable:
        if not isinstance(data, Mapping) or set(data) != {"rows"}:
            raise InvalidParameterError(
                "correction_table",
                "must be an object with exactly the key 'rows'",
                allowed='{"rows": 18 × [dx_mm, dz_mm, droll_deg]}',
            )
        return cls(rows=tuple(tuple(r) for r in data["rows"]))

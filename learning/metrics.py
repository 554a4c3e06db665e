"""Classification metrics over the 18 contact-state classes, and a confusion-matrix plot.

Labels are classes 1..18 (:mod:`learning.classes`); matrices and per-class vectors are indexed by
``class − 1``.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import numpy.typing as npt

from learning.classes import CLASSES, MOTIONS, N_CLASSES, validate_labels
from learning.errors import InvalidInputError


def _pair(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    t = validate_labels(y_true, field="y_true")
    p = validate_labels(y_pred, field="y_pred")
    if t.shape != p.shape:
        raise InvalidInputError("y_pred", f"has {p.size} labels for {t.size} true labels", allowed=f"{t.size} labels")
    return t, p


def accuracy(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> float:
    """Fraction of samples whose predicted class equals the true class, in [0, 1]."""
    t, p = _pair(y_true, y_pred)
    if t.size == 0:
        raise InvalidInputError("y_true", "is empty", allowed="at least one label")
    return float(np.mean(t == p))


#: Axis name -> column of :data:`learning.classes.MOTIONS` (Dx, Dz, Dφ sign).
AXES: dict[str, int] = {"x": 0, "z": 1, "roll": 2}


def axis_accuracy(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> dict[str, float]:
    """Per-axis accuracy in [0, 1]: the fraction of samples whose predicted class has the true class's
    sign of Dx (``"x"``), of Dz (``"z"``) and of the sleeve roll Dφ (``"roll"``).

    A class can be wrong while its x and z corrections are right, which is what the controller acts on.
    """
    t, p = _pair(y_true, y_pred)
    if t.size == 0:
        raise InvalidInputError("y_true", "is empty", allowed="at least one label")
    return {name: float(np.mean(MOTIONS[t - 1, col] == MOTIONS[p - 1, col])) for name, col in AXES.items()}


def confusion_matrix(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """(18, 18) int64 counts: row = true class − 1, column = predicted class − 1."""
    t, p = _pair(y_true, y_pred)
    flat = np.bincount((t - 1) * N_CLASSES + (p - 1), minlength=N_CLASSES * N_CLASSES)
    return flat.reshape(N_CLASSES, N_CLASSES).astype(np.int64)


def per_class_recall(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(18,) recall of each class (correct / true samples of it); NaN for a class absent from ``y_true``."""
    m = confusion_matrix(y_true, y_pred)
    support = m.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(support > 0, np.diag(m) / support, np.nan)


def plot_confusion(matrix: npt.ArrayLike, path: str | os.PathLike[str], *, title: str) -> Path:
    """Write an (18, 18) confusion matrix as a PNG heat map with counts; returns the path.

    Uses matplotlib's object API with the Agg canvas (no global backend switch), and writes to a temp
    name in the same directory before ``os.replace``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from learning.safe_npz import atomic_write_bytes

    m = np.asarray(matrix)
    if m.shape != (N_CLASSES, N_CLASSES) or m.dtype.kind not in "iuf" or not np.all(np.isfinite(m)) or np.any(m < 0):
        raise InvalidInputError("matrix", f"is {m.dtype} {m.shape}", allowed="(18, 18) non-negative counts")
    fig = Figure(figsize=(7.5, 6.5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    image = ax.imshow(m, cmap="Blues", origin="upper")
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04, label="samples")
    ticks = np.arange(N_CLASSES)
    ax.set_xticks(ticks, [str(k) for k in CLASSES], fontsize=7)
    ax.set_yticks(ticks, [str(k) for k in CLASSES], fontsize=7)
    ax.set_xlabel("predicted class")
    ax.set_ylabel("true class")
    ax.set_title(title)
    threshold = m.max() / 2 if m.max() > 0 else 1
    for i, j in zip(*np.nonzero(m), strict=True):
        value = m[i, j]
        text = f"{value:g}" if m.dtype.kind == "f" else str(int(value))
        ax.text(j, i, text, ha="center", va="center", fontsize=5.5, color="white" if value > threshold else "black")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    out = Path(path)
    atomic_write_bytes(out, buf.getvalue())
    return out

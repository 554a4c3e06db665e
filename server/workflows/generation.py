"""Virtual training data for a line type that was never probed (paper Section 5), and its ablation.

``generate_for_line`` runs the fuzzy generator of ``learning.fuzzy`` on a measured dataset of one line:
the magnitude scale for the target comes from the documented physics formula ``force_scale`` (source and
target LineType parameters), refined by ``calibrate_scale`` when one short calibration recording of the
target is given. ``rescale_for_line`` is the ablation without fuzzy inference: the measured samples,
multiplied by the same scale, with their measured labels.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from learning.classes import CLASSES
from learning.dataset import Dataset
from learning.errors import InvalidInputError
from learning.fuzzy import calibrate_scale, force_scale, generate_virtual
from sim.line_type import LineType


def source_line(dataset: Dataset) -> LineType:
    """The LineType a measured dataset was recorded with (``meta["line"]``, written by the probe)."""
    params = dataset.meta.get("line")
    if not isinstance(params, dict):
        raise InvalidInputError(
            "meta.line",
            "the source dataset does not record its line-type parameters",
            allowed="a dataset written by `liveline probe`",
        )
    return LineType.from_dict(params)


def check_calibration(manifest: Mapping[str, Any], target: LineType, *, field: str = "calibration") -> None:
    """Refuse a calibration recording that cannot calibrate ``target``: raise :class:`InvalidInputError`
    naming ``field`` unless it holds unflagged measured samples and, when it records its line type, that line
    has the target's parameters (its name may differ).

    ``manifest`` is a dataset's JSON manifest (:meth:`Dataset.manifest`), so a stored dataset is checked
    without loading it. Virtual samples are never flagged, so measured − flagged counts the usable rows.
    """
    counts = manifest.get("counts_per_source")
    measured = counts.get("measured", 0) if isinstance(counts, Mapping) else 0
    n_flagged = manifest.get("n_flagged", 0)
    usable = measured - n_flagged if isinstance(measured, int) and isinstance(n_flagged, int) else 0
    if usable <= 0:
        raise InvalidInputError(
            field, "has no unflagged measured samples (virtual data cannot calibrate)", allowed="a recording"
        )
    meta = manifest.get("meta")
    params = meta.get("line") if isinstance(meta, Mapping) else None
    if isinstance(params, dict):
        recorded = {k: v for k, v in LineType.from_dict(params).to_dict().items() if k != "name"}
        wanted = {k: v for k, v in target.to_dict().items() if k != "name"}
        if recorded != wanted:
            differ = sorted(k for k in wanted if recorded.get(k) != wanted[k])
            raise InvalidInputError(
                field,
                f"was recorded on line {params.get('name')!r}, whose {', '.join(differ)} differ from the target's",
                allowed=f"a recording of the target line {target.name!r}",
            )


def target_scale(source: Dataset, target: LineType, *, calibration: Dataset | None = None) -> float:
    """Force/moment magnitude ratio target : source (physics, refined by a calibration recording)."""
    scale = float(force_scale(source_line(source).to_dict(), target.to_dict()))
    if calibration is not None:
        check_calibration(calibration.manifest(), target)
        src = (source.source == "measured") & ~source.flagged
        cal = (calibration.source == "measured") & ~calibration.flagged
        # Class-matched when the calibration recording is labelled (a probe case), else by the fuzzy rules.
        cal_y = calibration.y[cal] if np.all(calibration.case[cal] > 0) else None
        scale = float(calibrate_scale(source.X[src], calibration.X[cal], source_y=source.y[src], calibration_y=cal_y))
    return scale


def generate_for_line(
    source: Dataset,
    target: LineType,
    *,
    n_samples: int = 5400,
    seed: int = 0,
    calibration: Dataset | None = None,
    require_all_classes: bool = True,
) -> Dataset:
    """Fuzzy virtual dataset for ``target`` from the measured (unflagged) samples of ``source``.

    ``require_all_classes=False`` accepts a source whose rule base cannot express some class (a short
    probe); those classes get no virtual samples and are listed in ``meta["classes_missing"]``.
    """
    keep = (source.source == "measured") & ~source.flagged
    if not keep.any():
        raise InvalidInputError("source", "has no unflagged measured samples", allowed="a probe dataset")
    scale = target_scale(source, target, calibration=calibration)
    X, y = generate_virtual(
        source.X[keep],
        source.y[keep],
        scale=scale,
        n_samples=n_samples,
        rng=np.random.default_rng(seed),
        require_all_classes=require_all_classes,
    )
    missing = sorted(set(CLASSES) - set(np.unique(y).tolist()))
    name = f"virtual-{target.name}-from-{source.meta.get('name', 'source')}-s{seed}"
    meta = {
        "name": name,
        "kind": "fuzzy",
        "seed": int(seed),
        "line": target.to_dict(),
        "scale": scale,
        "calibrated": calibration is not None,
        "source": source.meta.get("name"),
        "classes_missing": missing,
    }
    return Dataset.from_arrays(
        X,
        y,
        line=target.name,
        recording=name,
        case=0,
        time_s=0.0,
        source="virtual",
        flagged=False,
        meta=meta,
    )


def rescale_for_line(source: Dataset, target: LineType, *, calibration: Dataset | None = None) -> Dataset:
    """Ablation: the unflagged measured samples of ``source`` times the target scale, labels unchanged."""
    keep = (source.source == "measured") & ~source.flagged
    scale = target_scale(source, target, calibration=calibration)
    name = f"rescaled-{target.name}-from-{source.meta.get('name', 'source')}"
    meta = {
        "name": name,
        "kind": "rescaled",
        "line": target.to_dict(),
        "scale": scale,
        "source": source.meta.get("name"),
    }
    return Dataset.from_arrays(
        source.X[keep] * scale,
        source.y[keep],
        line=target.name,
        recording=name,
        case=0,
        time_s=source.time_s[keep],
        source="virtual",
        flagged=False,
        meta=meta,
    )

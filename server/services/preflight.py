"""The checks a job would run at its start, run when it is submitted: a 422 naming the request's field.

A job that is accepted (202) and then fails on a property of its inputs that was known at submission wastes
a queue slot and reports its error in the core's words (``meta.line``, ``y``, ``x``), not the request's. Each
function here checks one such property from what is cheap to read at submission (database rows, JSON
manifests; never a whole dataset) and raises :class:`~server.errors.Invalid` naming the request field.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from learning.fuzzy.rules import MIN_SAMPLES_PER_CLASS
from server.errors import Invalid
from sim.contact_state import FEATURE_COLUMNS
from sim.errors import SimError
from sim.ft_sensor import FTSensorConfig
from sim.line_type import LineType
from sim.protocol import ProbeProtocol

#: Distinct classes a training set needs. A classifier of one class answers it for every input, so its
#: hold-out accuracy is 1.0 whatever it learned; with two it has at least one boundary to learn.
MIN_TRAINING_CLASSES = 2
#: Largest prototype coordinate, in multiples of the F/T sensor's full scale of that feature's channel.
#: Every feature is a sensor reading, which the 12-bit A/D clips at ±full scale; a prototype 10 full scales
#: out is farther from every possible input than the whole sensor range is wide, which is a unit error
#: (mN for N) or garbage, not a model. The bound also keeps the squared distances far from overflowing.
MAX_PROTOTYPE_FULL_SCALES = 10.0


def check_source_line(meta: Mapping[str, Any] | None, *, field: str = "source_dataset_id") -> LineType:
    """The line type a generation source recorded (``meta["line"]``), or :class:`Invalid` naming ``field``."""
    params = (meta or {}).get("line")
    if not isinstance(params, Mapping):
        raise Invalid(
            "the dataset does not record its line-type parameters (meta.line), so no force scale can be derived",
            field=field,
            allowed="a dataset built from probe recordings or written by `liveline probe`",
        )
    try:
        return LineType.from_dict(params)
    except SimError as exc:
        raise Invalid(f"its meta.line is not a valid line type ({exc})", field=field) from None


def check_study_protocol(protocol: ProbeProtocol, *, field: str = "protocol.duration_s") -> None:
    """A study generates from its probe, which needs :data:`MIN_SAMPLES_PER_CLASS` samples of every class."""
    if protocol.samples_per_case >= MIN_SAMPLES_PER_CLASS:
        return
    minimum = (MIN_SAMPLES_PER_CLASS - 0.5) / protocol.sample_rate_hz  # samples_per_case rounds
    raise Invalid(
        f"{protocol.duration_s:g} s gives {protocol.samples_per_case} samples per case at "
        f"{protocol.sample_rate_hz:g} Hz; the fuzzy generator needs {MIN_SAMPLES_PER_CLASS} of every class",
        field=field,
        allowed=f">= {np.ceil(minimum * 1000) / 1000:g} s at {protocol.sample_rate_hz:g} Hz",
    )


def check_training_classes(counts: Iterable[Mapping[str, int] | None], *, field: str = "dataset_ids") -> None:
    """:class:`Invalid` naming ``field`` unless the datasets' ``counts_per_class`` cover 2+ classes together.

    ``counts``: each dataset's manifest ``counts_per_class`` (class as text -> samples); a missing one is
    skipped (the job then decides).
    """
    classes: set[int] = set()
    known = False
    for per_class in counts:
        if per_class is None:
            continue
        known = True
        classes |= {int(k) for k, n in per_class.items() if int(n) > 0}
    if known and len(classes) < MIN_TRAINING_CLASSES:
        raise Invalid(
            f"the datasets hold {len(classes)} class(es) ({sorted(classes)}); a classifier of one class scores "
            "1.0 on anything",
            field=field,
            allowed=f"datasets with samples of >= {MIN_TRAINING_CLASSES} classes together",
        )


def prototype_bound() -> np.ndarray:
    """Largest |coordinate| of a prototype per feature, in feature units (N, N·m)."""
    return MAX_PROTOTYPE_FULL_SCALES * FTSensorConfig().full_scale()[list(FEATURE_COLUMNS)]


def check_prototypes(model: Any, *, field: str = "upload.npz[prototypes]") -> None:
    """:class:`Invalid` naming ``field`` when a prototype, in feature units, is beyond :func:`prototype_bound`.

    Prototypes of a standardized model live in standardized units; they are mapped back through the
    model's ``mean_`` / ``scale_`` first.
    """
    W = np.asarray(model.prototypes_, dtype=np.float64)
    mean = getattr(model, "mean_", None)
    scale = getattr(model, "scale_", None)
    with np.errstate(over="ignore", invalid="ignore"):
        raw = W * np.asarray(scale) + np.asarray(mean) if mean is not None and scale is not None else W
    bound = prototype_bound()
    if raw.shape[1] != bound.size:
        return  # the feature count is the model file's check
    bad = ~(np.abs(raw) <= bound)  # NaN / inf count as beyond
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        raise Invalid(
            f"prototype {row} has {raw[row, col]:.3g} in feature {col}, beyond "
            f"{MAX_PROTOTYPE_FULL_SCALES:g}x the sensor's full scale",
            field=field,
            allowed="|value| <= " + ", ".join(f"{b:g}" for b in bound) + " per feature (N, N·m)",
        )

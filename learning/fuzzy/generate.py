"""Virtual learning data for an unseen line type (paper Section 5, Fig. 13).

The paper's only assumption: the force ratios of a contact state stay the same when the magnitudes
change with the line type. So a virtual sample is a *direction* taken from the measured ratio space of
the source line times a *magnitude* taken from the measured magnitude distribution times the target's
force scale; its label is what the fuzzy system infers from it, not the label of the source sample.

Sampling, per class region k (the n_samples are split evenly over the 18 regions, like 18 cases):

* direction: a measured contact sample of class k chosen at random, its ratio vector moved by
  Gaussian jitter of ``jitter`` × the rule's antecedent spread per ratio, renormalised to unit length
  (ratios live on the unit sphere), so the virtual directions cover and slightly widen the measured
  cloud of the class;
* magnitude: the wrench norm W = |(F, M/L)| of another measured contact sample of class k, times
  ``scale``; the virtual features are ``W·scale·r`` with the moments multiplied back by L.

Every class appears: if fuzzy inference gives no virtual sample some class k, candidates are redrawn
from region k with the jitter halved each round down to zero (then they are the exact measured
directions of class k) and the candidates inferred as k replace samples of the currently most frequent
class (n_samples stays fixed, no class is emptied). If even class k's own measured directions are never
inferred as k, the rule base cannot express the class and :class:`~learning.errors.LearningError` says so.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from learning.classes import CLASSES, N_CLASSES, validate_labels
from learning.errors import InvalidInputError, LearningError
from learning.fuzzy.ratios import as_features, contact_mask, wrench_norm, wrench_ratios
from learning.fuzzy.rules import CONTACT_FRACTION, FuzzyRuleBase

#: Default jitter of the sampled directions, in units of the rule's antecedent spread.
JITTER = 0.5
#: Halvings of the jitter tried when a class is missing; the last round uses no jitter at all.
_REPAIR_ROUNDS = 4


def _check_scale(scale: float) -> float:
    if (
        isinstance(scale, bool)
        or not isinstance(scale, (int, float, np.floating))
        or not np.isfinite(scale)
        or not scale > 0
    ):
        raise InvalidInputError("scale", f"{scale!r} is not a positive force scale", allowed="> 0, finite")
    return float(scale)


class _Regions:
    """Measured contact samples of each class: their ratio vectors and wrench norms."""

    def __init__(
        self, rule_base: FuzzyRuleBase, X: npt.NDArray[np.float64], y: npt.NDArray[np.int64], contact_fraction: float
    ) -> None:
        self.rule_base = rule_base
        self.ratios = wrench_ratios(X, length_m=rule_base.length_m)
        self.norms = wrench_norm(X, length_m=rule_base.length_m)
        self.members: dict[int, npt.NDArray[np.intp]] = {}
        for k in CLASSES:
            idx = np.flatnonzero(y == k)
            contact = idx[contact_mask(self.norms[idx], fraction=contact_fraction)]
            self.members[k] = contact if contact.size else idx

    def draw(
        self, k: int, n: int | None, *, jitter: float, scale: float, rng: np.random.Generator
    ) -> npt.NDArray[np.float64]:
        """``n`` virtual feature rows (n, 5) from region k; ``n=None``: one per measured direction."""
        idx = self.members[k]
        r = self.ratios[idx if n is None else rng.choice(idx, n)]
        n = r.shape[0]
        if jitter > 0:
            moved = r + jitter * self.rule_base.spreads[k - 1] * rng.standard_normal(r.shape)
            length = np.linalg.norm(moved, axis=1, keepdims=True)
            r = np.where(length > 0, moved / np.where(length > 0, length, 1.0), r)
        magnitude = self.norms[rng.choice(idx, n)] * scale
        X: npt.NDArray[np.float64] = r * magnitude[:, None]
        X[:, 3:] *= self.rule_base.length_m
        return X


def generate_virtual(
    source_X: npt.ArrayLike,
    source_y: npt.ArrayLike,
    *,
    scale: float,
    n_samples: int = 5400,
    rng: np.random.Generator | int,
    rule_base: FuzzyRuleBase | None = None,
    jitter: float = JITTER,
    contact_fraction: float | None = None,
    require_all_classes: bool = True,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Virtual features X (n_samples, 5) [N, N·m] and fuzzy labels y (n_samples,) for a target line.

    Args:
        source_X, source_y: measured features (n, 5) and labels 1..18 of the source line.
        scale: force scale target/source (:func:`learning.fuzzy.force_scale` or ``calibrate_scale``).
        n_samples: number of virtual samples (>= 18).
        rng: ``numpy.random.Generator`` or int seed.
        rule_base: a rule base already built from the same source data (built here when omitted).
        jitter: direction jitter in antecedent spreads (>= 0).
        contact_fraction: low-load cut of the source samples (default: the rule base's fit default).
        require_all_classes: raise when the rule base cannot express some class (module docstring);
            False leaves such a class out.
    """
    X = as_features(source_X, field="source_X")
    rb = rule_base if rule_base is not None else FuzzyRuleBase.from_measurements(X, source_y)
    y = validate_labels(source_y, field="source_y")
    if y.shape != (X.shape[0],):
        raise InvalidInputError(
            "source_y", f"shape {y.shape} does not match {X.shape[0]} samples", allowed="one label per row of source_X"
        )
    scale = _check_scale(scale)
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < N_CLASSES:
        raise InvalidInputError("n_samples", f"{n_samples!r} cannot cover every class", allowed=">= 18 integers")
    if not (np.isfinite(jitter) and jitter >= 0):
        raise InvalidInputError("jitter", f"{jitter!r} is not a non-negative number", allowed=">= 0")
    regions = _Regions(rb, X, y, CONTACT_FRACTION if contact_fraction is None else contact_fraction)
    rng = np.random.default_rng(rng)

    per_class = np.full(N_CLASSES, n_samples // N_CLASSES)
    per_class[: n_samples % N_CLASSES] += 1
    virtual = np.concatenate(
        [regions.draw(k, int(n), jitter=jitter, scale=scale, rng=rng) for k, n in zip(CLASSES, per_class, strict=True)]
    )
    labels = rb.infer(virtual).classes
    for k in CLASSES:
        if not np.any(labels == k):
            expressed = _repair(
                k, virtual, labels, regions, n_wanted=int(per_class[k - 1]), jitter=jitter, scale=scale, rng=rng
            )
            if not expressed and require_all_classes:
                raise LearningError(
                    f"class {k}: the fuzzy rule base infers none of class {k}'s measured "
                    f"directions as class {k}; its ratios are not distinguishable from "
                    f"another class's"
                )
    order = rng.permutation(n_samples)
    return virtual[order], labels[order]


def _repair(
    k: int,
    virtual: npt.NDArray[np.float64],
    labels: npt.NDArray[np.int64],
    regions: _Regions,
    *,
    n_wanted: int,
    jitter: float,
    scale: float,
    rng: np.random.Generator,
) -> bool:
    """Put class-k samples into ``virtual``/``labels`` in place (module docstring); False if none is inferred as k."""
    rounds = [(n_wanted, jitter / 2**i) for i in range(1, _REPAIR_ROUNDS)] + [(None, 0.0)]
    for n, j in rounds:
        candidates = regions.draw(k, n, jitter=j, scale=scale, rng=rng)
        keep = candidates[regions.rule_base.infer(candidates).classes == k][:n_wanted]
        if keep.shape[0]:
            counts = np.bincount(labels, minlength=N_CLASSES + 1)
            for row in keep:
                donor = int(np.argmax(counts))
                if counts[donor] < 2:
                    break
                slot = rng.choice(np.flatnonzero(labels == donor))
                virtual[slot], labels[slot] = row, k
                counts[donor] -= 1
                counts[k] += 1
            return True
    return False

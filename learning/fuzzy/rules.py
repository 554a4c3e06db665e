"""The 18-rule Larsen (product-max) fuzzy system mapping wrench ratios to the motion (x, z, roll).

Rule k (one per class of :mod:`learning.classes`):

    IF r₁ is C_k,1 AND … AND r₅ is C_k,5  THEN x is Dx(k), z is Dz(k), roll is Dφ(k)

Antecedents ``C_k,i`` are Gaussian membership functions (``skfuzzy.gaussmf``) with the robust centre
(median) and spread (1.4826·MAD, floored) of ratio i over the measured contact samples of class k.
Consequents are triangles (``skfuzzy.trimf``) of half-width 1 centred on the signs −1, 0, +1 (x, z) and
+1, −1 (roll) over the sampled output universe [−2, 2].

Inference, vectorised over samples:

* AND = product. With Gaussian antecedents the product is the diagonal-Gaussian likelihood of the class,
  so every ratio contributes (min would listen to the single worst ratio only and is flat in the others),
  it is smooth, and it is the t-norm of the same product family as Larsen's implication. It is computed
  as a sum of log-memberships and divided by the strongest rule's strength; the centroid is unchanged
  by a common factor of all firing strengths, and no sample ever has all rules underflow to zero.
* Implication = product (Larsen): rule k's consequent is ``w_k · μ_term(u)``.
* Aggregation = max over rules; defuzzification = centroid of the piecewise-linear aggregate on the
  sampled universe (the same exact-trapezoid centroid as ``skfuzzy.defuzz(..., 'centroid')``,
  written as two dot products).
* Crisp x, z become signs by rounding (|v| > 0.5 → ±1, else 0), roll by its sign (≥ 0 → +1);
  the signs give the class through :func:`learning.classes.class_of`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import skfuzzy as fuzz

from learning.classes import CLASSES, MOTIONS, N_CLASSES, class_of, validate_labels
from learning.errors import InvalidInputError
from learning.fuzzy.ratios import (
    RATIO_NAMES,
    as_features,
    characteristic_length,
    contact_mask,
    wrench_norm,
    wrench_ratios,
)

#: Names of the crisp outputs, in :attr:`FuzzyOutput.outputs` column order.
OUTPUT_NAMES: tuple[str, ...] = ("x", "z", "roll")
#: Term signs of each output (consequent triangles centred on these values).
OUTPUT_TERMS: dict[str, tuple[int, ...]] = {"x": (-1, 0, 1), "z": (-1, 0, 1), "roll": (1, -1)}
#: Smallest antecedent spread, in ratio units; keeps rules of tight classes from becoming needles.
SPREAD_FLOOR = 0.03
#: Samples below this fraction of their class's median wrench norm are left out of the MF fit.
CONTACT_FRACTION = 0.2
#: Fewest measured samples a class needs for its rule.
MIN_SAMPLES_PER_CLASS = 3
#: MAD → standard deviation for Gaussian data.
_MAD_TO_SIGMA = 1.4826
#: Sampled universes: ratio inputs on [−1, 1], outputs on [−2, 2].
INPUT_UNIVERSE = np.linspace(-1.0, 1.0, 2001)
OUTPUT_UNIVERSE = np.linspace(-2.0, 2.0, 201)
#: Samples per chunk of vectorised inference: (chunk, universe) temporaries that stay in the CPU cache.
_CHUNK = 256


def _class_table() -> npt.NDArray[np.int64]:
    """table[dx+1, dz+1, 0 if roll + else 1] = class, built from the codec once."""
    table = np.zeros((3, 3, 2), dtype=np.int64)
    for dx in (-1, 0, 1):
        for dz in (-1, 0, 1):
            for j, dphi in enumerate((1, -1)):
                table[dx + 1, dz + 1, j] = class_of(dx, dz, dphi)
    return table


_CLASS_TABLE = _class_table()


def centroid_weights(universe: npt.ArrayLike) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Weights (moment, area) with ``centroid = (mf @ moment) / (mf @ area)`` for a sampled MF.

    The integrals of the piecewise-linear interpolant on ``universe``, as ``skfuzzy.centroid`` computes
    them segment by segment: area h·(y₁+y₂)/2, first moment h·(u₁·(y₁+y₂)/2 + h·(y₁+2y₂)/6).
    """
    u = np.asarray(universe, dtype=np.float64)
    h = np.diff(u)
    area = np.zeros_like(u)
    moment = np.zeros_like(u)
    area[:-1] += h / 2
    area[1:] += h / 2
    moment[:-1] += h * u[:-1] / 2 + h**2 / 6
    moment[1:] += h * u[:-1] / 2 + h**2 / 3
    return moment, area


def output_term_mfs(universe: npt.NDArray[np.float64] = OUTPUT_UNIVERSE) -> dict[str, npt.NDArray[np.float64]]:
    """Consequent MFs per output: (n_terms, n_universe) triangles, rows in :data:`OUTPUT_TERMS` order."""
    return {
        name: np.stack([fuzz.trimf(universe, [s - 1.0, float(s), s + 1.0]) for s in signs])
        for name, signs in OUTPUT_TERMS.items()
    }


def rule_label(label: object) -> int:
    """``label`` as a rule number 1..18, or raise naming the ``label`` field."""
    if isinstance(label, bool) or not isinstance(label, (int, np.integer)) or not 1 <= label <= N_CLASSES:
        raise InvalidInputError("label", f"{label!r} is not a class", allowed="integers 1..18")
    return int(label)


def signs_to_classes(outputs: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """Crisp (x, z, roll) rows (n, 3) → classes (n,) by rounding x, z to signs and taking roll's sign."""
    dx = np.where(outputs[:, 0] > 0.5, 1, np.where(outputs[:, 0] < -0.5, -1, 0))
    dz = np.where(outputs[:, 1] > 0.5, 1, np.where(outputs[:, 1] < -0.5, -1, 0))
    roll = np.where(outputs[:, 2] >= 0, 0, 1)
    classes: npt.NDArray[np.int64] = _CLASS_TABLE[dx + 1, dz + 1, roll]
    return classes


class FuzzyOutput(NamedTuple):
    """Result of :meth:`FuzzyRuleBase.infer` for n samples."""

    outputs: npt.NDArray[np.float64]  #: (n, 3) crisp x, z, roll (dimensionless, in [−1, 1])
    classes: npt.NDArray[np.int64]  #: (n,) int64 classes 1..18
    firing: npt.NDArray[np.float64]  #: (n, 18) rule firing strengths divided by the strongest (max is 1)


@dataclass(frozen=True, eq=False)
class FuzzyRuleBase:
    """Eighteen Larsen rules over the wrench ratios; build with :meth:`from_measurements`.

    Attributes:
        length_m: characteristic length L dividing the moments in the ratios, m.
        centers: (18, 5) antecedent Gaussian centres, ratio units; row k−1 is class k.
        spreads: (18, 5) antecedent Gaussian standard deviations, ratio units (> 0).
        counts: (18,) measured samples each rule was fitted on.
    """

    length_m: float
    centers: npt.NDArray[np.float64]
    spreads: npt.NDArray[np.float64]
    counts: npt.NDArray[np.int64]
    # Derived in __post_init__ from the fixed output universe, so inference does not rebuild them.
    _centroid: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] = field(init=False, repr=False)
    _terms: dict[str, npt.NDArray[np.float64]] = field(init=False, repr=False)
    _supports: dict[str, list[tuple[slice, npt.NDArray[np.float64]]]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        shape = (N_CLASSES, len(RATIO_NAMES))
        for name in ("centers", "spreads"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            if arr.shape != shape or not np.all(np.isfinite(arr)):
                raise InvalidInputError(
                    name, f"shape {arr.shape} or values are invalid", allowed=f"finite array of shape {shape}"
                )
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not np.all(self.spreads > 0):
            raise InvalidInputError("spreads", "must be positive", allowed="> 0")
        counts = np.array(self.counts, dtype=np.int64)
        counts.setflags(write=False)
        object.__setattr__(self, "counts", counts)
        if not (np.isfinite(self.length_m) and self.length_m > 0):
            raise InvalidInputError("length_m", f"{self.length_m!r} is not a positive length", allowed="> 0 m")
        object.__setattr__(self, "length_m", float(self.length_m))
        moment, area = centroid_weights(OUTPUT_UNIVERSE)
        object.__setattr__(self, "_centroid", (moment, area))
        terms = output_term_mfs(OUTPUT_UNIVERSE)
        object.__setattr__(self, "_terms", terms)
        supports: dict[str, list[tuple[slice, npt.NDArray[np.float64]]]] = {}
        for name, mfs in terms.items():
            supports[name] = []
            for mf in mfs:
                nonzero = np.flatnonzero(mf > 0)
                support = slice(int(nonzero[0]), int(nonzero[-1]) + 1)
                supports[name].append((support, mf[support]))
        object.__setattr__(self, "_supports", supports)

    @classmethod
    def from_measurements(
        cls,
        X: npt.ArrayLike,
        y: npt.ArrayLike,
        *,
        length_m: float | None = None,
        spread_floor: float = SPREAD_FLOOR,
        contact_fraction: float = CONTACT_FRACTION,
    ) -> FuzzyRuleBase:
        """Design the membership functions from measured features ``X`` (n, 5) with labels ``y`` (n,).

        Every class 1..18 needs at least :data:`MIN_SAMPLES_PER_CLASS` samples. ``length_m`` defaults
        to :func:`~learning.fuzzy.ratios.characteristic_length` of ``X``. Per class, samples below
        ``contact_fraction`` of the class's median wrench norm are dropped (if enough remain), then
        centre = median and spread = max(1.4826·MAD, ``spread_floor``) per ratio.
        """
        X = as_features(X)
        y = validate_labels(y)
        if y.shape[0] != X.shape[0]:
            raise InvalidInputError(
                "y", f"has {y.shape[0]} labels for {X.shape[0]} samples", allowed="one label per row of X"
            )
        if not (np.isfinite(spread_floor) and spread_floor > 0):
            raise InvalidInputError("spread_floor", f"{spread_floor!r} is not positive", allowed="> 0")
        if not (np.isfinite(contact_fraction) and 0 <= contact_fraction < 1):
            raise InvalidInputError("contact_fraction", f"{contact_fraction!r} is out of range", allowed="[0, 1)")
        length = characteristic_length(X) if length_m is None else length_m
        ratios = wrench_ratios(X, length_m=length)
        norms = wrench_norm(X, length_m=length)
        centers = np.zeros((N_CLASSES, len(RATIO_NAMES)))
        spreads = np.zeros_like(centers)
        counts = np.zeros(N_CLASSES, dtype=np.int64)
        for k in CLASSES:
            members = np.flatnonzero(y == k)
            if members.size < MIN_SAMPLES_PER_CLASS:
                raise InvalidInputError(
                    "y",
                    f"class {k} has {members.size} samples",
                    allowed=f">= {MIN_SAMPLES_PER_CLASS} samples of every class 1..18",
                )
            contact = members[contact_mask(norms[members], fraction=contact_fraction)]
            used = contact if contact.size >= MIN_SAMPLES_PER_CLASS else members
            r = ratios[used]
            center = np.median(r, axis=0)
            mad = np.median(np.abs(r - center), axis=0)
            centers[k - 1] = center
            spreads[k - 1] = np.maximum(_MAD_TO_SIGMA * mad, spread_floor)
            counts[k - 1] = used.size
        return cls(length_m=length, centers=centers, spreads=spreads, counts=counts)

    # ---- inference -------------------------------------------------------------------------------
    def infer(self, X: npt.ArrayLike) -> FuzzyOutput:
        """Larsen product-max inference on feature rows ``X`` (n, 5) [N, N·m]; invariant to X → k·X, k > 0."""
        return self.infer_ratios(wrench_ratios(X, length_m=self.length_m))

    def infer_ratios(self, ratios: npt.ArrayLike) -> FuzzyOutput:
        """Larsen product-max inference on ratio rows (n, 5) (see :data:`RATIO_NAMES`)."""
        r = np.asarray(ratios, dtype=np.float64)
        if r.ndim != 2 or r.shape[1] != len(RATIO_NAMES) or not np.all(np.isfinite(r)):
            raise InvalidInputError(
                "ratios", f"shape {r.shape} or values are invalid", allowed="finite (n, 5) ratio rows"
            )
        firing = self.firing_strengths(r)
        outputs = np.empty((r.shape[0], len(OUTPUT_NAMES)))
        weights = np.stack(self._centroid, axis=1)
        for start in range(0, r.shape[0], _CHUNK):
            block = firing[start : start + _CHUNK]
            for j, name in enumerate(OUTPUT_NAMES):
                moment, area = (self.aggregate(block, name) @ weights).T
                outputs[start : start + _CHUNK, j] = moment / area
        return FuzzyOutput(outputs=outputs, classes=signs_to_classes(outputs), firing=firing)

    def log_firing_strengths(self, ratios: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Log of the product-AND firing strength of every rule, ``Σᵢ log gaussmf(rᵢ)``: (n, 18)."""
        z = (ratios[:, None, :] - self.centers[None, :, :]) / self.spreads[None, :, :]
        log_w: npt.NDArray[np.float64] = -0.5 * np.sum(z * z, axis=2)
        return log_w

    def firing_strengths(self, ratios: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Product-AND firing strength of every rule, divided by the strongest: (n, 18), max 1 per row."""
        log_w = self.log_firing_strengths(ratios)
        firing: npt.NDArray[np.float64] = np.exp(log_w - log_w.max(axis=1, keepdims=True))
        return firing

    def term_activations(self, firing: npt.NDArray[np.float64], output: str) -> npt.NDArray[np.float64]:
        """Strength of each consequent term of ``output``: max over the rules concluding it, (n, n_terms)."""
        column = OUTPUT_NAMES.index(output)
        return np.stack([firing[:, MOTIONS[:, column] == s].max(axis=1) for s in OUTPUT_TERMS[output]], axis=1)

    def aggregate(self, firing: npt.NDArray[np.float64], output: str) -> npt.NDArray[np.float64]:
        """Larsen aggregate of ``output`` over :data:`OUTPUT_UNIVERSE`: max_k w_k·μ_term(k)(u), (n, n_u)."""
        activation = self.term_activations(firing, output)
        result = np.zeros((firing.shape[0], OUTPUT_UNIVERSE.size))
        # Each triangle is zero outside its support, where it cannot raise the max.
        for t, (support, mf) in enumerate(self._supports[output]):
            np.maximum(result[:, support], activation[:, t : t + 1] * mf, out=result[:, support])
        return result

    # ---- membership functions as skfuzzy arrays --------------------------------------------------
    def input_mfs(self, label: int) -> npt.NDArray[np.float64]:
        """Antecedent MFs of rule ``label`` sampled on :data:`INPUT_UNIVERSE`: (5, n_universe)."""
        k = rule_label(label)
        return np.stack(
            [
                fuzz.gaussmf(INPUT_UNIVERSE, self.centers[k - 1, i], self.spreads[k - 1, i])
                for i in range(len(RATIO_NAMES))
            ]
        )

    def output_mfs(self) -> dict[str, npt.NDArray[np.float64]]:
        """Consequent term MFs per output sampled on :data:`OUTPUT_UNIVERSE` (copies)."""
        return {name: mfs.copy() for name, mfs in self._terms.items()}

"""Virtual learning data by fuzzy inference (paper Section 5, Figs. 13 and 14) — the public API.

The paper measures the 18 contact states on one line type only and generates LVQ training data for
other line types by fuzzy inference, assuming that *force ratios do not change when the magnitudes do*.
This package implements that in four parts:

1. **Scale-invariant inputs** (:mod:`learning.fuzzy.ratios`). The features (Fx, Fy, Fz [N], Mx, Mz [N·m])
   become the unit direction of ``(Fx, Fy, Fz, Mx/L, Mz/L)``: five signed ratios in [−1, 1]
   (:data:`RATIO_NAMES`). The characteristic length L (median |M| / median |F| of the measured data)
   makes forces and moments weigh alike. One common norm rather than separate force and moment
   directions: a component that is only noise (Mz when Dx = 0) stays small instead of being blown up to
   a random unit direction. :func:`wrench_ratios` is bit-exactly invariant to X → k·X (k > 0, ratios
   rounded to a 2⁻²⁰ grid) and maps the zero wrench to the zero vector.
2. **Rule base** (:mod:`learning.fuzzy.rules`). 18 rules "IF the ratios look like class k THEN x, z,
   roll are class k's". Antecedents: ``skfuzzy.gaussmf`` per class and ratio with the median and
   1.4826·MAD of the class's measured contact samples (samples below 20 % of the class's median load are
   left out; spreads floored at 0.03) — robust to transients and outliers. Consequents: triangles on
   −1/0/+1 (x, z) and +1/−1 (roll) over [−2, 2]. AND = product (the Gaussian likelihood: every ratio
   counts; evaluated as a log-sum, so nothing underflows), Larsen product implication, max aggregation,
   centroid; crisp x, z rounded to signs, roll by sign, class by :func:`learning.classes.class_of`.
   Vectorised over samples; :mod:`learning.fuzzy.reference` re-evaluates it with skfuzzy primitives and
   as a skfuzzy ``ControlSystem`` (min implication, the closest skfuzzy has) for tests and benchmarks.
3. **Force scale** (:mod:`learning.fuzzy.scale`). :func:`force_scale` from line physics: lateral
   contact force of a line bent through the same geometry ∝ EI·(δ − c/2) (A → B: 2.5/12 = 0.208);
   :func:`calibrate_scale` measures it from a short calibration recording (class-matched median ratio
   of wrench norms, or a median of quantile ratios).
4. **Generation** (:mod:`learning.fuzzy.generate`). :func:`generate_virtual` samples directions from
   the measured ratio cloud of each class (with jitter), magnitudes from the measured magnitudes times
   the scale, labels every sample by fuzzy inference, and guarantees all 18 classes.

:func:`plot_membership_functions` draws the Fig. 14 analogue (PNG).
"""

from __future__ import annotations

from learning.fuzzy.generate import generate_virtual
from learning.fuzzy.plot import plot_membership_functions
from learning.fuzzy.ratios import RATIO_NAMES, wrench_norm, wrench_ratios
from learning.fuzzy.rules import OUTPUT_NAMES, FuzzyOutput, FuzzyRuleBase
from learning.fuzzy.scale import calibrate_scale, force_scale

__all__ = [
    "RATIO_NAMES",
    "OUTPUT_NAMES",
    "FuzzyOutput",
    "FuzzyRuleBase",
    "wrench_ratios",
    "wrench_norm",
    "force_scale",
    "calibrate_scale",
    "generate_virtual",
    "plot_membership_functions",
]

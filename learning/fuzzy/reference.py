"""Reference evaluations of a :class:`~learning.fuzzy.rules.FuzzyRuleBase` with scikit-fuzzy itself.

Two slow, per-sample paths used to audit and benchmark the vectorised inference:

* :func:`infer_direct` — the same Larsen product-max system written with skfuzzy primitives only:
  ``interp_membership`` on the sampled antecedent MFs, product AND, ``w·μ`` implication, ``np.fmax``
  aggregation, ``defuzz(..., 'centroid')``. It agrees with :meth:`FuzzyRuleBase.infer` up to the linear
  interpolation of the sampled Gaussians (the vectorised path evaluates them exactly).
* :func:`control_system` — the same rule base as a ``skfuzzy.control.ControlSystem``. Its
  implication is hard-coded to min (Mamdani clipping), so this is the closest skfuzzy can express:
  product AND (``and_func=np.multiply``), **min** implication, max aggregation, centroid.
"""

from __future__ import annotations

import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from learning.classes import CLASSES, motion_of
from learning.fuzzy.ratios import RATIO_NAMES
from learning.fuzzy.rules import (
    INPUT_UNIVERSE,
    OUTPUT_NAMES,
    OUTPUT_TERMS,
    OUTPUT_UNIVERSE,
    FuzzyRuleBase,
    signs_to_classes,
)

_TERM_LABELS = {-1: "minus", 0: "zero", 1: "plus"}
#: Antecedent variable names usable as skfuzzy labels (the ratio names contain '/' and '·').
INPUT_LABELS: tuple[str, ...] = ("rFx", "rFy", "rFz", "rMx", "rMz")


def infer_direct(rule_base: FuzzyRuleBase, ratios: np.ndarray) -> tuple[np.ndarray, int]:
    """Crisp (x, z, roll) and class of one ratio vector (5,), rule by rule with skfuzzy primitives."""
    r = np.asarray(ratios, dtype=np.float64)
    strengths = []
    for k in CLASSES:
        mfs = rule_base.input_mfs(k)
        grades = [fuzz.interp_membership(INPUT_UNIVERSE, mfs[i], r[i]) for i in range(len(RATIO_NAMES))]
        strengths.append(float(np.prod(grades)))
    terms = rule_base.output_mfs()
    crisp = np.empty(len(OUTPUT_NAMES))
    for j, name in enumerate(OUTPUT_NAMES):
        aggregate = np.zeros_like(OUTPUT_UNIVERSE)
        for k, w in zip(CLASSES, strengths, strict=True):
            term = OUTPUT_TERMS[name].index(motion_of(k)[j])
            aggregate = np.fmax(aggregate, w * terms[name][term])
        crisp[j] = fuzz.defuzz(OUTPUT_UNIVERSE, aggregate, "centroid")
    return crisp, int(signs_to_classes(crisp[None, :])[0])


def control_system(rule_base: FuzzyRuleBase) -> ctrl.ControlSystem:
    """The 18 rules as a skfuzzy ControlSystem (product AND, min implication, max, centroid)."""
    inputs = [ctrl.Antecedent(INPUT_UNIVERSE, label) for label in INPUT_LABELS]
    for k in CLASSES:
        for i, antecedent in enumerate(inputs):
            antecedent[f"c{k}"] = fuzz.gaussmf(INPUT_UNIVERSE, rule_base.centers[k - 1, i], rule_base.spreads[k - 1, i])
    terms = rule_base.output_mfs()
    outputs = {}
    for name in OUTPUT_NAMES:
        consequent = ctrl.Consequent(OUTPUT_UNIVERSE, name, defuzzify_method="centroid")
        for t, sign in enumerate(OUTPUT_TERMS[name]):
            consequent[_TERM_LABELS[sign]] = terms[name][t]
        outputs[name] = consequent
    rules = []
    for k in CLASSES:
        antecedent = inputs[0][f"c{k}"]
        for variable in inputs[1:]:
            antecedent = antecedent & variable[f"c{k}"]
        motion = motion_of(k)
        consequents = [outputs[name][_TERM_LABELS[motion[j]]] for j, name in enumerate(OUTPUT_NAMES)]
        rules.append(ctrl.Rule(antecedent, consequents, label=f"class {k}", and_func=np.multiply))
    return ctrl.ControlSystem(rules)


def simulate_control_system(simulation: ctrl.ControlSystemSimulation, ratios: np.ndarray) -> tuple[np.ndarray, int]:
    """Crisp (x, z, roll) and class of one ratio vector (5,) through a ControlSystemSimulation.

    Raises whatever skfuzzy raises when no rule fires for an output (its centroid is undefined then).
    """
    simulation.inputs({label: float(v) for label, v in zip(INPUT_LABELS, ratios, strict=True)})
    simulation.compute()
    crisp = np.array([simulation.output[name] for name in OUTPUT_NAMES])
    return crisp, int(signs_to_classes(crisp[None, :])[0])

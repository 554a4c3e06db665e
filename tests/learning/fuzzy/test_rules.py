"""Scale-invariant ratios and the Larsen rule base (learning/fuzzy/ratios.py, learning/fuzzy/rules.py)."""

from __future__ import annotations

import numpy as np
import pytest
import skfuzzy as fuzz
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from skfuzzy import control as ctrl

from learning.classes import CLASSES, MOTIONS, class_of
from learning.errors import InvalidInputError
from learning.fuzzy import RATIO_NAMES, FuzzyRuleBase, wrench_ratios
from learning.fuzzy.ratios import DEFAULT_LENGTH_M, characteristic_length, wrench_norm
from learning.fuzzy.reference import control_system, infer_direct, simulate_control_system
from learning.fuzzy.rules import OUTPUT_UNIVERSE, centroid_weights, signs_to_classes
from tests.learning.fuzzy_data import LEVER_M, synthetic_probe

magnitudes = st.floats(min_value=1e-6, max_value=1e4, allow_nan=False, allow_infinity=False)
components = st.one_of(st.just(0.0), magnitudes, magnitudes.map(lambda v: -v))
rows = st.lists(st.lists(components, min_size=5, max_size=5), min_size=1, max_size=8).map(np.array)
factors = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False)


@pytest.fixture(scope="module")
def measured():
    return synthetic_probe(120, rng=1)


@pytest.fixture(scope="module")
def rule_base(measured):
    return FuzzyRuleBase.from_measurements(*measured)


# ---- ratios ------------------------------------------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(X=rows, k=factors, length=st.sampled_from([DEFAULT_LENGTH_M, 0.013, 0.5]))
def test_ratios_are_exactly_invariant_to_scaling(X, k, length):
    assert np.array_equal(wrench_ratios(k * X, length_m=length), wrench_ratios(X, length_m=length))


@settings(max_examples=200, deadline=None)
@given(X=rows)
def test_ratios_are_unit_directions_with_the_wrench_signs(X):
    r = wrench_ratios(X, length_m=0.1)
    w = X.copy()
    w[:, 3:] /= 0.1
    nonzero = np.any(w != 0, axis=1)
    assert np.allclose(np.linalg.norm(r[nonzero], axis=1), 1.0, atol=3e-6)
    assert np.all(r[~nonzero] == 0)
    share = np.abs(w) / np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-300)
    visible = share > 1e-6  # smaller shares may round to zero on the 2⁻²⁰ ratio grid
    assert np.all(np.sign(r[visible]) == np.sign(w[visible]))
    assert np.all(np.abs(r) <= 1.0)


def test_zero_wrench_has_zero_ratios_and_a_class(rule_base):
    zero = np.zeros((3, 5))
    assert np.array_equal(wrench_ratios(zero), zero)
    assert np.array_equal(wrench_norm(zero), np.zeros(3))
    out = rule_base.infer(zero)
    assert np.all(np.isfinite(out.outputs))
    assert set(out.classes.tolist()) <= set(CLASSES)


@pytest.mark.parametrize(
    "bad, field",
    [
        (np.full((2, 5), np.nan), "X"),
        (np.ones((2, 4)), "X"),
        (np.ones((2, 5, 1)), "X"),
    ],
)
def test_ratios_reject_malformed_features(bad, field):
    with pytest.raises(InvalidInputError) as err:
        wrench_ratios(bad)
    assert err.value.field == field


def test_ratios_reject_a_nonpositive_length():
    with pytest.raises(InvalidInputError, match="length_m"):
        wrench_ratios(np.ones((1, 5)), length_m=0.0)


def test_characteristic_length_balances_moments_and_forces(measured):
    X, _ = measured
    length = characteristic_length(X)
    assert characteristic_length(37.0 * X) == pytest.approx(length)
    # The synthetic moments are lever × force-like terms with a 0.08 m lever.
    assert 0.3 * LEVER_M < length < 3 * LEVER_M
    w = X.copy()
    w[:, 3:] /= length
    assert np.median(np.linalg.norm(w[:, 3:], axis=1)) == pytest.approx(np.median(np.linalg.norm(w[:, :3], axis=1)))
    no_moments = X.copy()
    no_moments[:, 3:] = 0
    assert characteristic_length(no_moments) == DEFAULT_LENGTH_M


# ---- rule base design --------------------------------------------------------------------------------
def test_membership_functions_follow_the_measured_sign_patterns(rule_base):
    fx, fz, mz = rule_base.centers[:, 0], rule_base.centers[:, 2], rule_base.centers[:, 4]
    dx, dz = MOTIONS[:, 0], MOTIONS[:, 1]
    assert np.all(np.sign(fx[dx != 0]) == dx[dx != 0])
    assert np.all(np.sign(mz[dx != 0]) == -dx[dx != 0])
    assert np.all(np.sign(fz[dz != 0]) == dz[dz != 0])
    assert np.all(rule_base.spreads >= 0.03)
    assert np.all(rule_base.counts >= 100)
    mfs = rule_base.input_mfs(7)
    assert mfs.shape == (len(RATIO_NAMES), 2001)
    assert np.allclose(mfs.max(axis=1), 1.0, atol=1e-3)


def test_rule_base_needs_every_class(measured):
    X, y = measured
    keep = y != 12
    with pytest.raises(InvalidInputError, match="class 12") as err:
        FuzzyRuleBase.from_measurements(X[keep], y[keep])
    assert err.value.field == "y"
    with pytest.raises(InvalidInputError) as err:
        FuzzyRuleBase.from_measurements(X, y[:-1])
    assert err.value.field == "y"


@pytest.mark.parametrize("seed, magnitude_N, noise_N", [(2, 5.0, 0.15), (3, 40.0, 0.5), (4, 1.5, 0.05)])
def test_source_samples_get_their_own_labels(seed, magnitude_N, noise_N):
    X, y = synthetic_probe(150, rng=seed, magnitude_N=magnitude_N, noise_N=noise_N)
    rb = FuzzyRuleBase.from_measurements(X, y)
    assert np.mean(rb.infer(X).classes == y) >= 0.90
    held_out_X, held_out_y = synthetic_probe(50, rng=seed + 100, magnitude_N=magnitude_N, noise_N=noise_N)
    assert np.mean(rb.infer(held_out_X).classes == held_out_y) >= 0.85


def test_gross_outliers_do_not_move_the_rules(measured):
    X, y = measured
    rng = np.random.default_rng(5)
    bad = rng.random(len(y)) < 0.08
    polluted = X.copy()
    polluted[bad] = rng.normal(0, 30.0, (bad.sum(), 5)) * np.array([1, 1, 1, LEVER_M, LEVER_M])
    rb = FuzzyRuleBase.from_measurements(polluted, y)
    assert np.mean(rb.infer(X[~bad]).classes == y[~bad]) >= 0.90


# ---- inference -------------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(X=rows, k=factors)
def test_fuzzy_output_is_unchanged_by_scaling_the_wrench(rule_base, X, k):
    a, b = rule_base.infer(X), rule_base.infer(k * X)
    assert np.array_equal(a.outputs, b.outputs)
    assert np.array_equal(a.classes, b.classes)


@settings(max_examples=30, deadline=None)
@given(k=factors, seed=st.integers(0, 2**32 - 1))
def test_measured_like_samples_keep_their_class_under_scaling(measured, rule_base, k, seed):
    X, _ = measured
    picks = np.random.default_rng(seed).choice(len(X), 50)
    assert np.array_equal(rule_base.infer(k * X[picks]).classes, rule_base.infer(X[picks]).classes)


def test_firing_strengths_are_relative_to_the_strongest_rule(rule_base, measured):
    out = rule_base.infer(measured[0])
    assert np.allclose(out.firing.max(axis=1), 1.0)
    assert np.all((out.firing >= 0) & (out.firing <= 1))
    assert np.all(np.abs(out.outputs) <= 1.0 + 1e-12)


def test_a_rule_centre_infers_its_own_class(rule_base):
    for k in CLASSES:
        center = rule_base.centers[k - 1]
        assert rule_base.infer_ratios((center / np.linalg.norm(center))[None, :]).classes[0] == k


def test_sign_rounding_uses_the_codec():
    outputs = np.array([[0.51, -0.51, 0.0], [-0.49, 0.49, -1e-9], [-1.0, 1.0, 0.7]])
    expected = [class_of(1, -1, 1), class_of(0, 0, -1), class_of(-1, 1, 1)]
    assert signs_to_classes(outputs).tolist() == expected


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, OUTPUT_UNIVERSE.size, elements=st.one_of(st.just(0.0), st.floats(1e-6, 1.0))))
def test_vectorised_centroid_is_skfuzzys_centroid(mf):
    mf = mf.copy()
    mf[100] = max(mf[100], 1e-3)
    moment, area = centroid_weights(OUTPUT_UNIVERSE)
    assert (mf @ moment) / (mf @ area) == pytest.approx(fuzz.defuzz(OUTPUT_UNIVERSE, mf, "centroid"), abs=1e-9)


def _probe_points(rule_base, measured):
    """Measured samples of every class plus points between neighbouring rules' centres (several fire)."""
    X, y = measured
    ratios = wrench_ratios(X, length_m=rule_base.length_m)
    picks = [np.flatnonzero(y == k)[i] for k in CLASSES for i in (0, 7)]
    points = [ratios[i] for i in picks]
    centers = rule_base.centers
    for a in range(18):
        gap = np.sum(((centers - centers[a]) / rule_base.spreads[a]) ** 2, axis=1)
        gap[a] = np.inf
        b = int(np.argmin(gap))
        segment = [(1 - t) * centers[a] + t * centers[b] for t in np.linspace(0, 1, 201)]
        segment = np.array(segment) / np.linalg.norm(segment, axis=1, keepdims=True)
        log_w = rule_base.log_firing_strengths(segment)
        tie = int(np.argmin(np.abs(log_w[:, a] - log_w[:, b])))
        points.extend(segment[max(tie - 3, 0) : tie + 4 : 3])
    points = np.array(points)
    # The direct path multiplies interpolated grades; far from every rule they underflow to zero.
    strongest = np.exp(rule_base.log_firing_strengths(points).max(axis=1))
    return points[strongest > 1e-12]


def test_vectorised_inference_matches_direct_skfuzzy_evaluation(rule_base, measured):
    points = _probe_points(rule_base, measured)
    assert len(points) >= 50
    fast = rule_base.infer_ratios(points)
    for i, r in enumerate(points):
        crisp, label = infer_direct(rule_base, r)
        assert np.allclose(crisp, fast.outputs[i], atol=2e-3), (i, crisp, fast.outputs[i])
        margin = min(abs(abs(crisp[0]) - 0.5), abs(abs(crisp[1]) - 0.5), abs(crisp[2]))
        if margin > 5e-3:
            assert label == fast.classes[i]


def test_skfuzzy_control_system_on_the_same_rules_agrees_on_classes(rule_base, measured):
    X, y = measured
    ratios = wrench_ratios(X, length_m=rule_base.length_m)
    picks = [np.flatnonzero(y == k)[3] for k in CLASSES]
    simulation = ctrl.ControlSystemSimulation(control_system(rule_base))
    ours = rule_base.infer_ratios(ratios[picks]).classes
    theirs = [simulate_control_system(simulation, ratios[i])[1] for i in picks]
    assert np.mean(np.array(theirs) == ours) >= 0.85

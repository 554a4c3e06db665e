"""Virtual data generation for an unseen line type (learning/fuzzy/generate.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from sklearn.neighbors import KNeighborsClassifier

from learning.classes import CLASSES, N_CLASSES
from learning.errors import InvalidInputError, LearningError
from learning.fuzzy import FuzzyRuleBase, generate_virtual, wrench_norm, wrench_ratios
from learning.fuzzy.ratios import contact_mask
from learning.fuzzy.rules import CONTACT_FRACTION
from tests.learning.fuzzy_data import synthetic_probe


@pytest.fixture(scope="module")
def measured():
    return synthetic_probe(120, rng=11)


@pytest.fixture(scope="module")
def rule_base(measured):
    return FuzzyRuleBase.from_measurements(*measured)


def test_default_generation_covers_every_class_evenly(measured):
    X, y = generate_virtual(*measured, scale=0.2, rng=0)
    assert X.shape == (5400, 5) and X.dtype == np.float64 and np.all(np.isfinite(X))
    assert y.shape == (5400,) and y.dtype == np.int64
    counts = np.bincount(y, minlength=N_CLASSES + 1)[1:]
    assert np.all(counts > 0)
    # Directions are drawn evenly per class region; fuzzy labels mostly agree with the region.
    assert counts.min() >= 0.8 * 300 and counts.max() <= 1.2 * 300


def test_labels_are_the_fuzzy_inference_of_the_virtual_samples(measured, rule_base):
    X, y = generate_virtual(*measured, scale=0.5, n_samples=900, rng=1, rule_base=rule_base)
    assert np.array_equal(y, rule_base.infer(X).classes)


def test_generation_is_reproducible_from_the_seed(measured, rule_base):
    a = generate_virtual(*measured, scale=0.5, n_samples=360, rng=7, rule_base=rule_base)
    b = generate_virtual(*measured, scale=0.5, n_samples=360, rng=np.random.default_rng(7), rule_base=rule_base)
    c = generate_virtual(*measured, scale=0.5, n_samples=360, rng=8, rule_base=rule_base)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


@settings(max_examples=15, deadline=None)
@given(scale=st.floats(min_value=1e-3, max_value=1e3), seed=st.integers(0, 2**32 - 1))
def test_generated_magnitudes_are_measured_magnitudes_times_the_scale(measured, rule_base, scale, seed):
    X, y = measured
    virtual, _ = generate_virtual(X, y, scale=scale, n_samples=360, rng=seed, rule_base=rule_base)
    source = wrench_norm(X, length_m=rule_base.length_m)
    source = np.sort(source[contact_mask(source, fraction=CONTACT_FRACTION)])
    unscaled = wrench_norm(virtual, length_m=rule_base.length_m) / scale
    nearest = source[np.clip(np.searchsorted(source, unscaled), 0, source.size - 1)]
    below = source[np.clip(np.searchsorted(source, unscaled) - 1, 0, source.size - 1)]
    gap = np.minimum(np.abs(nearest - unscaled), np.abs(below - unscaled))
    assert np.all(gap <= 1e-9 * unscaled)
    assert np.median(unscaled) == pytest.approx(np.median(source), rel=0.15)


def test_virtual_ratios_cover_the_measured_ratio_space(measured, rule_base):
    X, y = measured
    virtual, labels = generate_virtual(X, y, scale=3.0, n_samples=1800, rng=2, rule_base=rule_base)
    r_src = wrench_ratios(X, length_m=rule_base.length_m)
    r_virt = wrench_ratios(virtual, length_m=rule_base.length_m)
    # Every virtual direction lies near some measured direction ...
    nearest, _ = cKDTree(r_src).query(r_virt)
    assert np.quantile(nearest, 0.95) < 0.1
    # ... and each class's virtual cloud sits on its measured cloud and is about as wide.
    for k in CLASSES:
        src, virt = r_src[y == k], r_virt[labels == k]
        assert np.allclose(np.median(virt, axis=0), np.median(src, axis=0), atol=0.05)
        assert np.all(np.std(virt, axis=0) >= 0.5 * np.minimum(np.std(src, axis=0), rule_base.spreads[k - 1]))


def test_every_class_appears_even_with_one_sample_each_and_wild_jitter(measured, rule_base):
    for seed in range(5):
        X, y = generate_virtual(*measured, scale=1.0, n_samples=18, rng=seed, rule_base=rule_base, jitter=6.0)
        assert sorted(y.tolist()) == list(CLASSES)
        assert np.array_equal(y, rule_base.infer(X).classes)


def test_an_inexpressible_class_is_an_error_not_a_silent_gap(measured):
    X, y = measured
    # Class 10 measured exactly like class 9: both rules fire equally everywhere, the roll output is a
    # tie decided by rounding, so one of the two classes can never be inferred.
    twin = X.copy()
    twin[y == 10] = X[y == 9]
    with pytest.raises(LearningError, match=r"class (9|10)\b"):
        generate_virtual(twin, y, scale=1.0, n_samples=180, rng=0)


def test_an_inexpressible_class_can_be_left_out_on_request(measured):
    X, y = measured
    twin = X.copy()
    twin[y == 10] = X[y == 9]
    Xv, yv = generate_virtual(twin, y, scale=1.0, n_samples=180, rng=0, require_all_classes=False)
    present = set(np.unique(yv).tolist())
    assert len(yv) == 180 and Xv.shape == (180, 5)
    assert len({9, 10} - present) == 1  # exactly one of the twins is gone, every other class is kept
    assert set(CLASSES) - {9, 10} <= present


def test_virtual_data_teach_a_classifier_the_target_line():
    source_X, source_y = synthetic_probe(150, rng=21, magnitude_N=6.0)
    target_X, target_y = synthetic_probe(60, rng=22, magnitude_N=6.0 * 0.2)
    virtual_X, virtual_y = generate_virtual(source_X, source_y, scale=0.2, rng=3)
    source_only = KNeighborsClassifier(1).fit(source_X, source_y).score(target_X, target_y)
    with_virtual = (
        KNeighborsClassifier(1)
        .fit(np.vstack([source_X, virtual_X]), np.concatenate([source_y, virtual_y]))
        .score(target_X, target_y)
    )
    assert with_virtual >= source_only + 0.2


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"scale": 0.0}, "scale"),
        ({"scale": float("nan")}, "scale"),
        ({"scale": 1.0, "n_samples": 17}, "n_samples"),
        ({"scale": 1.0, "jitter": -1.0}, "jitter"),
    ],
)
def test_generation_rejects_bad_arguments(measured, rule_base, kwargs, field):
    with pytest.raises(InvalidInputError) as err:
        generate_virtual(*measured, rng=0, rule_base=rule_base, **kwargs)
    assert err.value.field == field

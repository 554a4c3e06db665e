"""LVQClassifier: scikit-learn conformance, newlvq neuron allocation, LVQ1/OLVQ1/GLVQ/LVQ2.1 rules, compiled vs numpy,
and the stability of training with more epochs on overlapping, probe-shaped data."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import parametrize_with_checks

from learning import LVQClassifier, lvq_kernels
from learning.classes import MOTIONS
from learning.errors import InvalidInputError
from learning.lvq import allocate_neurons


@parametrize_with_checks([LVQClassifier(), LVQClassifier(algorithm="lvq1", lr_schedule="constant")])
def test_sklearn_conventions(estimator, check):
    check(estimator)


def paper_like(n_per_class=60, seed=0, noise=0.7):
    """Small synthetic 18-class set with class-dependent wrench directions (N, N·m)."""
    rng = np.random.default_rng(seed)
    m = MOTIONS.astype(float)
    dx, dz, dphi = m[:, 0], m[:, 1], m[:, 2]
    centres = np.stack(
        [4 * dx, -8 - 1.5 * abs(dx) - 1.5 * abs(dz), 4 * dz, 2 * dz + 2.5 * dphi, 2 * dx - 1.5 * dphi], 1
    )
    y = np.repeat(np.arange(1, 19), n_per_class)
    X = centres[y - 1] * rng.lognormal(0, 0.2, (y.size, 1)) + rng.normal(0, noise, (y.size, 5))
    return X, y


def probe_like(n_per_class=100, seed=0, no_contact=0.25, outliers=0.02):
    """Synthetic probe-shaped data: each class a ray of contact wrenches from the origin (magnitude uniform in
    [0, 1.5]), a share ``no_contact`` of every class at the zero wrench (the line not yet touching: the same
    features for all 18 classes), and ``outliers`` scaled ×8 (a jam). Roll sign only tilts Mx a little."""
    rng = np.random.default_rng(seed)
    m = MOTIONS.astype(float)
    dx, dz, dphi = m[:, 0], m[:, 1], m[:, 2]
    direction = np.stack([-8 * dx, 3 + 2 * abs(dx) + 2 * abs(dz), 8 * dz, 1.2 * dz - 0.3 * dphi, -1.2 * dx], 1)
    y = np.repeat(np.arange(1, 19), n_per_class)
    magnitude = rng.uniform(0, 1.5, (y.size, 1))
    magnitude[rng.random(y.size) < no_contact] = 0.0
    X = direction[y - 1] * magnitude + rng.normal(0, 0.05, (y.size, 5))
    jam = rng.random(y.size) < outliers
    X[jam] *= 8
    return X, y


MATLAB = {"algorithm": "lvq1", "lr_schedule": "constant"}
EPOCH_CURVE = (1, 2, 5, 10, 20, 50, 100)


# -- neuron allocation (newlvq) -------------------------------------------------------------------------
def test_thirty_neurons_over_18_equal_classes_follow_newlvq():
    counts = allocate_neurons(np.full(18, 1 / 18), 30)
    indices = np.array([k * 30 // 18 for k in range(19)])  # exact floor(cumsum(PC)·S1)
    assert counts.tolist() == np.diff(indices).tolist()
    assert (counts == 1).sum() == 6 and (counts == 2).sum() == 12


@given(st.lists(st.integers(1, 50), min_size=1, max_size=18), st.integers(1, 60))
def test_allocation_is_newlvq_whenever_that_gives_every_class_a_neuron(weights, extra):
    w = np.array(weights)
    s1 = len(weights) + extra
    counts = allocate_neurons(w / w.sum(), s1)
    assert counts.sum() == s1 and counts.min() >= 1
    exact = np.diff(np.concatenate([[0], np.cumsum(w) * s1 // w.sum()]))
    if exact.min() >= 1:
        assert counts.tolist() == exact.tolist()


def test_allocation_repairs_a_class_that_rounds_to_zero():
    # newlvq gives [0, 3]; the starved class takes one neuron from the richest class.
    assert allocate_neurons(np.array([0.01, 0.99]), 3).tolist() == [1, 2]
    assert allocate_neurons(np.array([0.02, 0.02, 0.96]), 4).tolist() == [1, 1, 2]


def test_fewer_neurons_than_classes_is_refused():
    with pytest.raises(InvalidInputError) as info:
        allocate_neurons(np.full(18, 1 / 18), 12)
    assert info.value.field == "n_prototypes"


def test_fitted_layers_match_the_allocation():
    X, y = paper_like(20)
    model = LVQClassifier(random_state=0, max_epochs=2).fit(X, y)
    assert model.prototypes_.shape == (30, 5) and model.W2_.shape == (18, 30)
    assert np.all(model.W2_.sum(axis=0) == 1) and set(np.unique(model.W2_)) == {0.0, 1.0}
    assert (
        model.prototype_classes_.tolist()
        == np.repeat(np.arange(1, 19), allocate_neurons(np.full(18, 1 / 18), 30)).tolist()
    )
    assert np.array_equal(model.classes_[np.argmax(model.W2_, axis=0)], model.prototype_classes_)


def test_class_shares_override_the_target_frequencies():
    X, y = paper_like(10)
    shares = np.ones(18)
    shares[0] = 13.0  # class 1 gets 13/30 of the neurons
    model = LVQClassifier(class_shares=shares, max_epochs=0, random_state=0).fit(X, y)
    assert (model.prototype_classes_ == 1).sum() == 13
    with pytest.raises(InvalidInputError) as info:
        LVQClassifier(class_shares=np.ones(3)).fit(X, y)
    assert info.value.field == "class_shares"


# -- the learning rules ----------------------------------------------------------------------------------
finite = st.floats(-10, 10, allow_nan=False)
RULES = [("compiled", lvq_kernels.lvq1_train), ("reference", lvq_kernels.lvq1_reference)]


@pytest.mark.parametrize("name, rule", RULES)
@settings(max_examples=60, deadline=None)
@given(
    W=arrays(np.float64, (4, 3), elements=finite),
    p=arrays(np.float64, (3,), elements=finite),
    label=st.integers(0, 1),
    lr=st.floats(0.001, 0.5),
)
def test_lvq1_moves_only_the_winner_by_lr_times_p_minus_w(name, rule, W, p, label, lr):
    proto_label = np.array([0, 0, 1, 1])
    d = ((W - p) ** 2).sum(axis=1)
    assume(np.sum(d == d.min()) == 1)
    winner = int(np.argmin(d))
    before = W.copy()
    rule(W, proto_label, p[None, :], np.array([label]), np.zeros((1, 1), np.int64), lr, 0, 0)
    sign = 1.0 if proto_label[winner] == label else -1.0
    expected = before.copy()
    expected[winner] = before[winner] + (sign * lr) * (p - before[winner])
    assert np.array_equal(W, expected)
    # Toward the sample by a factor (1 − lr) when right, away by (1 + lr) when wrong.
    np.testing.assert_allclose(
        np.linalg.norm(p - W[winner]), (1 - sign * lr) * np.linalg.norm(p - before[winner]), rtol=1e-9, atol=1e-9
    )


@pytest.mark.parametrize("rule", [lvq_kernels.lvq21_train, lvq_kernels.lvq21_reference])
def test_lvq21_updates_only_mixed_pairs_inside_the_window(rule):
    lr, threshold = 0.1, (1 - 0.25) / (1 + 0.25)
    W0 = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 10.0]])
    p = np.array([[0.45, 0.0]])  # d1/d2 = 0.45/0.55 > 0.6: inside the window
    W = W0.copy()
    rule(W, np.array([0, 1, 2]), p, np.array([0]), np.zeros((1, 1), np.int64), lr, threshold)
    assert np.array_equal(W[0], W0[0] + lr * (p[0] - W0[0]))  # right class: toward
    assert np.array_equal(W[1], W0[1] - lr * (p[0] - W0[1]))  # wrong class: away
    assert np.array_equal(W[2], W0[2])
    for proto_label, y, sample in (
        ([0, 0, 2], [0], p),  # same class pair: textbook LVQ2.1 leaves it (MATLAB's learnlv2 would not)
        ([0, 1, 2], [2], p),  # neither of the two is right
        ([0, 1, 2], [0], np.array([[0.1, 0.0]])),  # d1/d2 = 0.11 outside the window
    ):
        W = W0.copy()
        rule(W, np.array(proto_label), sample, np.array(y), np.zeros((1, 1), np.int64), lr, threshold)
        assert np.array_equal(W, W0)


def sigma_of(beta, d_plus, d_minus):
    """σ(1 − σ) of GLVQ's sigmoid at μ = (d⁺ − d⁻)/(d⁺ + d⁻)."""
    sigma = 1 / (1 + np.exp(-beta * (d_plus - d_minus) / (d_plus + d_minus)))
    return sigma * (1 - sigma)


KERNEL_PAIRS = {
    "lvq1": (lvq_kernels.lvq1_train, lvq_kernels.lvq1_reference, ()),
    "olvq1": (lvq_kernels.olvq1_train, lvq_kernels.olvq1_reference, ("alpha",)),
    "glvq": (lvq_kernels.glvq_train, lvq_kernels.glvq_reference, ("scale2", "beta")),
}


@pytest.mark.parametrize("total_steps", [0, 3 * 270])
@pytest.mark.parametrize("name", sorted(KERNEL_PAIRS))
def test_compiled_kernels_agree_with_the_numpy_reference(name, total_steps):
    X, y = paper_like(15, seed=3)
    y_idx = y - 1
    rng = np.random.default_rng(1)
    proto_label = np.repeat(np.arange(18), allocate_neurons(np.full(18, 1 / 18), 30))
    W0 = X[rng.integers(0, len(X), 30)].copy()
    orders = rng.permuted(np.tile(np.arange(len(X)), (3, 1)), axis=1)
    compiled, reference, extra = KERNEL_PAIRS[name]
    Wc, Wr = W0.copy(), W0.copy()
    ac, ar = np.full(30, 0.05), np.full(30, 0.05)
    for W, rule, alpha in ((Wc, compiled, ac), (Wr, reference, ar)):
        args = {"alpha": alpha, "scale2": float(X.var(0).sum()), "beta": 10.0}
        # Two calls (epoch 0, then epochs 1-2) must give one schedule, as fit's chunked orders do.
        rule(W, proto_label, X, y_idx, orders[:1], 0.05, 0, total_steps, *(args[k] for k in extra))
        rule(W, proto_label, X, y_idx, orders[1:], 0.05, len(X), total_steps, *(args[k] for k in extra))
    assert not np.array_equal(Wc, W0)
    np.testing.assert_allclose(Wc, Wr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ac, ar, rtol=1e-12)


def test_compiled_lvq21_agrees_with_the_numpy_reference():
    X, y = paper_like(15, seed=3)
    rng = np.random.default_rng(1)
    proto_label = np.repeat(np.arange(18), allocate_neurons(np.full(18, 1 / 18), 30))
    W0 = X[rng.integers(0, len(X), 30)].copy()
    orders = rng.permuted(np.tile(np.arange(len(X)), (3, 1)), axis=1)
    Wc, Wr = W0.copy(), W0.copy()
    lvq_kernels.lvq21_train(Wc, proto_label, X, y - 1, orders, 0.01, 0.6)
    lvq_kernels.lvq21_reference(Wr, proto_label, X, y - 1, orders, 0.01, 0.6)
    assert not np.array_equal(Wc, W0)
    np.testing.assert_allclose(Wc, Wr, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rule", [lvq_kernels.olvq1_train, lvq_kernels.olvq1_reference])
@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    lr=st.floats(0.001, 1.0),
    linear=st.booleans(),
    start=st.floats(0.0, 1.0),
)
def test_olvq1_step_sizes_stay_in_zero_to_lr(rule, seed, lr, linear, start):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(40, 2))
    y = rng.integers(0, 2, 40)  # random labels: many wrong wins push the step sizes up to the cap
    W = rng.normal(size=(4, 2))
    alpha = np.full(4, max(start * lr, 1e-12))
    orders = rng.permuted(np.tile(np.arange(40), (5, 1)), axis=1)
    rule(W, np.array([0, 0, 1, 1]), X, y, orders, lr, 0, 200 if linear else 0, alpha)
    assert np.all(alpha > 0) and np.all(alpha <= lr)
    assert np.all(np.isfinite(W))


def test_olvq1_step_size_follows_kohonens_recursion():
    W = np.array([[0.0, 0.0], [10.0, 10.0]])
    X = np.array([[1.0, 0.0]])
    alpha = np.array([0.25, 0.25])
    right = np.zeros((1, 1), np.int64)
    lvq_kernels.olvq1_train(W, np.array([0, 1]), X, np.array([0]), right, 0.5, 0, 0, alpha)
    assert W[0, 0] == 0.25 and alpha[0] == 0.25 / 1.25  # right win: α/(1 + α)
    lvq_kernels.olvq1_train(W, np.array([0, 1]), X, np.array([1]), right, 0.5, 0, 0, alpha)
    assert alpha[0] == pytest.approx(0.2 / 0.8)  # wrong win: α/(1 − α)
    for _ in range(5):
        lvq_kernels.olvq1_train(W, np.array([0, 1]), X, np.array([1]), right, 0.5, 0, 0, alpha)
    assert alpha[0] == 0.5 and alpha[1] == 0.25  # capped at lr; the loser's step size is untouched


@pytest.mark.parametrize("rule", [lvq_kernels.glvq_train, lvq_kernels.glvq_reference])
@settings(max_examples=60, deadline=None)
@given(
    W=arrays(np.float64, (4, 3), elements=finite),
    p=arrays(np.float64, (3,), elements=finite),
    label=st.integers(0, 1),
    lr=st.floats(0.001, 0.2),
    beta=st.floats(0.0, 50.0),
)
def test_glvq_pulls_the_nearest_right_and_pushes_the_nearest_wrong_prototype(rule, W, p, label, lr, beta):
    proto_label = np.array([0, 0, 1, 1])
    d = ((W - p) ** 2).sum(axis=1)
    own = proto_label == label
    # A clear nearest in each group: a near-tie (128 vs 128 + 3e-14) is decided by the summation order,
    # which the kernel need not share with this test.
    assume(all(np.ptp(d[group]) > 1e-9 * d[group].max() for group in (own, ~own)) and d.min() > 1e-6)
    plus = int(np.flatnonzero(own)[np.argmin(d[own])])
    minus = int(np.flatnonzero(~own)[np.argmin(d[~own])])
    before = W.copy()
    rule(W, proto_label, p[None, :], np.array([label]), np.zeros((1, 1), np.int64), lr, 0, 0, 1.0, beta)
    after = ((W - p) ** 2).sum(axis=1)
    assume(16 * sigma_of(beta, d[plus], d[minus]) * lr * min(d[plus], d[minus]) / (d[plus] + d[minus]) ** 2 > 1e-9)
    assert after[plus] < d[plus] and after[minus] > d[minus]
    others = [i for i in range(4) if i not in (plus, minus)]
    assert np.array_equal(W[others], before[others])
    # Gains clipped at 1: never past the sample, never pushed by more than its own distance.
    assert np.sqrt(after[minus]) <= 2 * np.sqrt(d[minus]) + 1e-9
    total = d[plus] + d[minus]
    sigma = 1 / (1 + np.exp(-beta * (d[plus] - d[minus]) / total))
    g_minus = min(16 * sigma * (1 - sigma) * lr * d[plus] / total**2, 1.0)
    np.testing.assert_allclose(W[minus], before[minus] - g_minus * (p - before[minus]), rtol=1e-12, atol=1e-12)


def test_glvq_repulsion_fades_with_the_distance_of_the_wrong_prototype():
    # LVQ1 pushes a far wrong winner away by lr of its distance (growing with it); GLVQ's push falls off.
    p = np.array([[0.0, 0.0]])
    pushes = []
    for far in (2.0, 20.0, 200.0):
        W = np.array([[1.0, 0.0], [far, 0.0]])
        lvq_kernels.glvq_train(W, np.array([0, 1]), p, np.array([0]), np.zeros((1, 1), np.int64), 0.01, 0, 0, 1.0, 0.0)
        pushes.append(W[1, 0] - far)
    assert pushes[0] > pushes[1] > pushes[2] > 0


@pytest.mark.parametrize("params", [{}, MATLAB, {"algorithm": "olvq1"}, {"algorithm": "glvq", "standardize": True}])
def test_every_rule_converges_on_separable_data(params):
    rng = np.random.default_rng(0)
    centres = rng.uniform(-20, 20, (6, 3))
    y = np.repeat(np.arange(1, 7), 40)
    X = centres[y - 1] + rng.normal(0, 0.3, (y.size, 3))
    model = LVQClassifier(n_prototypes=12, random_state=0, **params).fit(X, y)
    assert model.score(X, y) == 1.0
    # Converged: ten more epochs at the (linearly decayed) end of training hardly move the prototypes.
    longer = LVQClassifier(n_prototypes=12, random_state=0, max_epochs=110, **params).fit(X, y)
    assert np.abs(longer.prototypes_ - model.prototypes_).max() < 0.5


def test_nearest_one_kernel_matches_argmin_and_flags_non_finite():
    rng = np.random.default_rng(0)
    W = rng.normal(size=(30, 5))
    mean, scale = rng.normal(size=5), rng.uniform(0.5, 2, 5)
    for x in rng.normal(size=(50, 5)):
        assert lvq_kernels.nearest_one(W, x, mean, scale) == np.argmin((((x - mean) / scale - W) ** 2).sum(1))
    assert lvq_kernels.nearest_one(W, np.full(5, np.nan), mean, scale) == -1


# -- the estimator -----------------------------------------------------------------------------------------
def test_learns_paper_like_data_and_class_samples_beats_midpoint():
    X, y = paper_like(60, seed=0)
    Xt, yt = paper_like(60, seed=1)
    assert LVQClassifier(random_state=0).fit(X, y).score(Xt, yt) >= 0.88
    ours = LVQClassifier(random_state=0, **MATLAB).fit(X, y).score(Xt, yt)
    midpoint = LVQClassifier(init="midpoint", random_state=0, **MATLAB).fit(X, y).score(Xt, yt)
    assert ours >= 0.88
    assert ours > midpoint + 0.05


def _epoch_curve(params, seed=0):
    X, y = probe_like(seed=seed)
    Xv, yv = probe_like(seed=seed + 100)
    return [LVQClassifier(max_epochs=e, random_state=seed, **params).fit(X, y).score(Xv, yv) for e in EPOCH_CURVE]


@pytest.mark.parametrize("seed", [0, 1])
def test_default_keeps_its_accuracy_with_more_epochs_on_overlapping_data(seed):
    # The paper's 100 epochs (30 neurons, lr 0.01) must not be worse than the best shorter run beyond noise.
    curve = _epoch_curve({}, seed)
    assert curve[-1] >= max(curve) - 0.02, curve
    assert curve[-1] > 2 / 18  # learnt something (chance is 1/18)


def test_matlab_lvq1_collapses_on_the_same_data():
    # Why the default is not learnlv1: on these data it peaks early, then its prototypes run away.
    curve = _epoch_curve(MATLAB)
    assert max(curve) > 0.35 and curve[-1] < 0.1, curve


def test_inits_before_training():
    X, y = paper_like(20)
    mid = LVQClassifier(init="midpoint", max_epochs=0).fit(X, y).prototypes_
    assert np.allclose(mid, 0.5 * (X.min(0) + X.max(0)))
    model = LVQClassifier(max_epochs=0, random_state=0).fit(X, y)
    for w, c in zip(model.prototypes_, model.prototype_classes_, strict=True):
        members = X[y == c]
        assert np.all(w >= members.min(0)) and np.all(w <= members.max(0))  # inside its class's box


def test_same_seed_same_model_and_generator_accepted():
    X, y = paper_like(10)
    a = LVQClassifier(random_state=5, max_epochs=5).fit(X, y).prototypes_
    b = LVQClassifier(random_state=5, max_epochs=5).fit(X, y).prototypes_
    c = LVQClassifier(random_state=6, max_epochs=5).fit(X, y).prototypes_
    g = LVQClassifier(random_state=np.random.default_rng(5), max_epochs=5).fit(X, y).prototypes_
    assert np.array_equal(a, b) and not np.array_equal(a, c) and np.array_equal(a, g)


@pytest.mark.parametrize("algorithm", ["glvq", "lvq1", "olvq1"])
@settings(max_examples=15, deadline=None)
@given(shift=arrays(np.float64, (5,), elements=st.floats(-50, 50)), k=st.floats(0.1, 10))
def test_training_commutes_with_translation_and_scaling(algorithm, shift, k):
    X, y = paper_like(8)
    base = LVQClassifier(random_state=0, max_epochs=3, algorithm=algorithm).fit(X, y)
    moved = LVQClassifier(random_state=0, max_epochs=3, algorithm=algorithm).fit(k * X + shift, y)
    np.testing.assert_allclose(moved.prototypes_, k * base.prototypes_ + shift, rtol=1e-7, atol=1e-6 * (1 + k))


def test_feature_order_does_not_matter():
    X, y = paper_like(8)
    perm = np.array([3, 0, 4, 1, 2])
    base = LVQClassifier(random_state=0, max_epochs=3).fit(X, y)
    permuted = LVQClassifier(random_state=0, max_epochs=3).fit(X[:, perm], y)
    np.testing.assert_allclose(permuted.prototypes_, base.prototypes_[:, perm], atol=1e-10)


def test_standardize_stores_the_training_statistics_and_removes_units():
    X, y = paper_like(20)
    model = LVQClassifier(standardize=True, random_state=0, max_epochs=5).fit(X, y)
    np.testing.assert_allclose(model.mean_, X.mean(0))
    np.testing.assert_allclose(model.scale_, X.std(0))
    units = np.array([1.0, 1.0, 1.0, 1000.0, 1000.0])  # N·m -> N·mm changes nothing after standardizing
    other = LVQClassifier(standardize=True, random_state=0, max_epochs=5).fit(X * units, y)
    np.testing.assert_allclose(other.prototypes_, model.prototypes_, atol=1e-9)
    assert np.array_equal(other.predict(X * units), model.predict(X))
    assert not hasattr(LVQClassifier(max_epochs=1).fit(X, y), "mean_")


def test_lvq21_fine_tuning_changes_the_prototypes():
    X, y = paper_like(20)
    a = LVQClassifier(random_state=0, max_epochs=10).fit(X, y)
    b = LVQClassifier(random_state=0, max_epochs=10, lvq2_epochs=2).fit(X, y)
    assert not np.allclose(a.prototypes_, b.prototypes_)
    assert b.n_iter_ == 12


@pytest.mark.parametrize("standardize", [False, True])
def test_predict_one_agrees_with_predict_and_decision_function(standardize):
    X, y = paper_like(20)
    model = LVQClassifier(random_state=0, standardize=standardize, max_epochs=10).fit(X, y)
    batch = model.predict(X)
    assert [model.predict_one(x) for x in X] == batch.tolist()
    assert isinstance(model.predict_one(X[0]), int)
    assert model.predict_one(X[0].tolist()) == batch[0]
    assert np.array_equal(model.classes_[np.argmax(model.decision_function(X), axis=1)], batch)


def test_predict_one_errors():
    X, y = paper_like(5)
    with pytest.raises(NotFittedError):
        LVQClassifier().predict_one(X[0])
    model = LVQClassifier(max_epochs=1).fit(X, y)
    with pytest.raises(InvalidInputError, match="shape"):
        model.predict_one(np.zeros(4))
    with pytest.raises(InvalidInputError, match="finite"):
        model.predict_one(np.array([np.nan, 0, 0, 0, 0]))
    refit = model.fit(X[::-1], y[::-1])  # a refit must not keep the old prototypes for predict_one
    assert [refit.predict_one(x) for x in X] == refit.predict(X).tolist()


def test_binary_decision_function_sign():
    X = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 5.0], [5.1, 5.0]])
    model = LVQClassifier(n_prototypes=2, max_epochs=5, random_state=0).fit(X, [3, 3, 8, 8])
    score = model.decision_function(X)
    assert score.shape == (4,) and np.all((score > 0) == (model.predict(X) == 8))


@pytest.mark.parametrize(
    "params, field",
    [
        ({"n_prototypes": 0}, "n_prototypes"),
        ({"learning_rate": 0.0}, "learning_rate"),
        ({"learning_rate": 1.5}, "learning_rate"),
        ({"max_epochs": -1}, "max_epochs"),
        ({"max_epochs": 2.5}, "max_epochs"),
        ({"init": "random"}, "init"),
        ({"algorithm": "lvq3"}, "algorithm"),
        ({"lr_schedule": "exponential"}, "lr_schedule"),
        ({"glvq_beta": -1.0}, "glvq_beta"),
        ({"glvq_beta": 1e4}, "glvq_beta"),
        ({"lvq2_epochs": -2}, "lvq2_epochs"),
        ({"lvq2_window": 1.0}, "lvq2_window"),
        ({"standardize": "yes"}, "standardize"),
        ({"random_state": -3}, "random_state"),
        ({"n_prototypes": 10}, "n_prototypes"),
    ],
)
def test_bad_parameters_name_the_field(params, field):
    X, y = paper_like(3)
    with pytest.raises(InvalidInputError) as info:
        LVQClassifier(**params).fit(X, y)
    assert info.value.field == field


def test_olvq1_exposes_its_step_sizes_and_other_rules_do_not():
    X, y = paper_like(10)
    model = LVQClassifier(algorithm="olvq1", learning_rate=0.05, max_epochs=5, random_state=0).fit(X, y)
    assert model.step_sizes_.shape == (30,) and np.all((model.step_sizes_ > 0) & (model.step_sizes_ <= 0.05))
    assert not hasattr(model.set_params(algorithm="glvq").fit(X, y), "step_sizes_")

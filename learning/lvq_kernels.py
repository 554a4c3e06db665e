"""Inner loops of LVQ training and single-sample recall, compiled with numba, and their numpy references.

Kohonen's rules update prototypes per sample in a data-dependent order, so they cannot be vectorised
over samples; a per-sample Python loop costs ~3 s for 100 epochs of 5400 samples, the compiled loop
~0.1 s. The ``*_reference`` functions are plain numpy with the same arithmetic, used in the tests to check
the compiled loops (and readable as the definition of the rules).

Conventions: ``W`` (S1, d) float64 prototypes, updated in place; ``proto_label`` (S1,) int64 class index of
each prototype; ``X`` (n, d) float64 samples; ``y`` (n,) int64 class index; ``orders`` (E, n) int64, one
presentation order per epoch. Distances are Euclidean; ties go to the lower prototype index (MATLAB ``compet``).

Learning-rate schedule: ``lr`` is the rate at step 0. With ``total_steps`` = 0 it stays constant (MATLAB);
otherwise presentation number t (counted from ``first_step``, so a training split into several calls keeps
one schedule) uses ``lr · (1 − t / total_steps)``, the linear decrease to zero of Kohonen's LVQ_PAK.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _nearest(W: np.ndarray, x: np.ndarray) -> int:
    best = 0
    best_d = np.inf
    for i in range(W.shape[0]):
        d = 0.0
        for j in range(W.shape[1]):
            diff = x[j] - W[i, j]
            d += diff * diff
        if d < best_d:
            best_d = d
            best = i
    return best


@njit(cache=True, nogil=True)
def _rate(lr: float, step: int, total_steps: int) -> float:
    if total_steps > 0:
        return lr * (1.0 - step / total_steps)
    return lr


@njit(cache=True, nogil=True)
def lvq1_train(
    W: np.ndarray,
    proto_label: np.ndarray,
    X: np.ndarray,
    y: np.ndarray,
    orders: np.ndarray,
    lr: float,
    first_step: int,
    total_steps: int,
) -> None:
    """LVQ1 (paper eq. 1, MATLAB ``learnlv1``): the winner moves by ±lr·(p − w), + if its class is right.

    A wrong winner is pushed away by the factor (1 + lr) of its distance; on overlapping classes one
    prototype that wins mostly wrong samples is pushed out of the data, keeps winning (everything else is
    farther) and grows geometrically, so LVQ1 can diverge with more epochs.
    """
    n = first_step
    for e in range(orders.shape[0]):
        for t in range(orders.shape[1]):
            rate = _rate(lr, n, total_steps)
            n += 1
            k = orders[e, t]
            i = _nearest(W, X[k])
            step = rate if proto_label[i] == y[k] else -rate
            for j in range(W.shape[1]):
                W[i, j] += step * (X[k, j] - W[i, j])


@njit(cache=True, nogil=True)
def _olvq1_next(alpha: float, right: bool, cap: float) -> float:
    """Kohonen's OLVQ1 step-size recursion α ← α / (1 + s·α), s = +1 right / −1 wrong, capped at ``cap``."""
    if right:
        alpha = alpha / (1.0 + alpha)
    elif alpha * (1.0 + cap) >= cap:  # α/(1 − α) would reach the cap (or divide by zero at α = 1)
        alpha = cap
    else:
        alpha = alpha / (1.0 - alpha)
    return min(alpha, cap)


@njit(cache=True, nogil=True)
def olvq1_train(
    W: np.ndarray,
    proto_label: np.ndarray,
    X: np.ndarray,
    y: np.ndarray,
    orders: np.ndarray,
    lr: float,
    first_step: int,
    total_steps: int,
    alpha: np.ndarray,
) -> None:
    """OLVQ1 (Kohonen): LVQ1 where winner i moves by ±α_i·(p − w_i) with its own step size ``alpha[i]``.

    ``alpha`` (S1,) float64 is updated in place by α_i ← α_i / (1 + s·α_i) and capped at the schedule's
    rate (``lr`` when constant), so every α_i stays in (0, lr]. Right wins shrink α_i like 1/wins; a
    prototype that keeps winning wrong samples keeps the cap, so OLVQ1 alone does not stop the divergence
    of :func:`lvq1_train`.
    """
    n = first_step
    for e in range(orders.shape[0]):
        for t in range(orders.shape[1]):
            cap = _rate(lr, n, total_steps)
            n += 1
            k = orders[e, t]
            i = _nearest(W, X[k])
            right = proto_label[i] == y[k]
            a = min(alpha[i], cap)
            step = a if right else -a
            for j in range(W.shape[1]):
                W[i, j] += step * (X[k, j] - W[i, j])
            alpha[i] = _olvq1_next(a, right, cap)


@njit(cache=True, nogil=True)
def glvq_train(
    W: np.ndarray,
    proto_label: np.ndarray,
    X: np.ndarray,
    y: np.ndarray,
    orders: np.ndarray,
    lr: float,
    first_step: int,
    total_steps: int,
    scale2: float,
    beta: float,
) -> None:
    """GLVQ (Sato & Yamada 1996), stochastic gradient descent of f(μ), μ = (d⁺ − d⁻)/(d⁺ + d⁻) in [−1, 1].

    d⁺ / d⁻ are the squared distances to the nearest prototype of the sample's class (w⁺) and of any
    other class (w⁻); f is the logistic sigmoid of β·μ, scaled so f'(0) = 1: f'(μ) = 4σ(βμ)(1 − σ(βμ))
    (β = 0 gives f(μ) = μ). With rate r = lr·``scale2`` (``scale2`` = the data's total variance, which
    makes ``lr`` dimensionless and the fit equivariant to scaling the features), w⁺ moves toward p by
    g⁺ = 4r·f'(μ)·d⁻/(d⁺ + d⁻)² of (p − w⁺) and w⁻ away by g⁻ = 4r·f'(μ)·d⁺/(d⁺ + d⁻)² of (p − w⁻).
    g⁻ falls like 1/d⁻ for a far wrong prototype, so repulsion is bounded and prototypes cannot run away
    as in LVQ1; the sigmoid gives little weight to samples deep inside another class (μ near 1: the
    ambiguous and outlying ones), which would otherwise keep dragging prototypes. Gains are clipped at
    1 (never past the sample, never pushed by more than its own distance), which only acts when
    d⁺ + d⁻ is tiny against the data spread. Samples without a prototype of their own class or of
    another class are skipped.
    """
    n = first_step
    S1 = W.shape[0]
    for e in range(orders.shape[0]):
        for t in range(orders.shape[1]):
            rate = _rate(lr, n, total_steps) * scale2
            n += 1
            k = orders[e, t]
            plus = -1
            minus = -1
            d_plus = np.inf
            d_minus = np.inf
            for i in range(S1):
                d = 0.0
                for j in range(W.shape[1]):
                    diff = X[k, j] - W[i, j]
                    d += diff * diff
                if proto_label[i] == y[k]:
                    if d < d_plus:
                        d_plus = d
                        plus = i
                elif d < d_minus:
                    d_minus = d
                    minus = i
            if plus < 0 or minus < 0:
                continue
            total = d_plus + d_minus
            if total <= 0.0:
                continue
            sigma = 1.0 / (1.0 + np.exp(-beta * (d_plus - d_minus) / total))
            slope = 4.0 * sigma * (1.0 - sigma)
            g_plus = min(4.0 * rate * slope * d_minus / (total * total), 1.0)
            g_minus = min(4.0 * rate * slope * d_plus / (total * total), 1.0)
            for j in range(W.shape[1]):
                W[plus, j] += g_plus * (X[k, j] - W[plus, j])
                W[minus, j] -= g_minus * (X[k, j] - W[minus, j])


@njit(cache=True, nogil=True)
def lvq21_train(
    W: np.ndarray,
    proto_label: np.ndarray,
    X: np.ndarray,
    y: np.ndarray,
    orders: np.ndarray,
    lr: float,
    threshold: float,
) -> None:
    """Textbook LVQ2.1 (Kohonen): with nearest w1 and second-nearest w2 of different classes, one of them
    right, and d1/d2 > ``threshold`` = (1 − window)/(1 + window), the right one moves toward p by lr·(p − w)
    and the wrong one away from p by the same rule."""
    S1 = W.shape[0]
    for e in range(orders.shape[0]):
        for t in range(orders.shape[1]):
            k = orders[e, t]
            i1 = -1
            i2 = -1
            d1 = np.inf
            d2 = np.inf
            for i in range(S1):
                d = 0.0
                for j in range(W.shape[1]):
                    diff = X[k, j] - W[i, j]
                    d += diff * diff
                if d < d1:
                    i2 = i1
                    d2 = d1
                    i1 = i
                    d1 = d
                elif d < d2:
                    i2 = i
                    d2 = d
            if i2 < 0 or proto_label[i1] == proto_label[i2]:
                continue
            if proto_label[i1] == y[k]:
                good = i1
                bad = i2
            elif proto_label[i2] == y[k]:
                good = i2
                bad = i1
            else:
                continue
            ratio = np.sqrt(d1 / d2) if d2 > 0.0 else 1.0
            if ratio <= threshold:
                continue
            for j in range(W.shape[1]):
                W[good, j] += lr * (X[k, j] - W[good, j])
                W[bad, j] += -lr * (X[k, j] - W[bad, j])


@njit(cache=True, nogil=True)
def nearest_one(W: np.ndarray, x: np.ndarray, mean: np.ndarray, scale: np.ndarray) -> int:
    """Index of the prototype nearest to ``(x − mean) / scale`` (one sample, no allocation).

    Returns −1 when no distance is finite (x holds NaN or inf)."""
    best = 0
    best_d = np.inf
    for i in range(W.shape[0]):
        d = 0.0
        for j in range(W.shape[1]):
            diff = (x[j] - mean[j]) / scale[j] - W[i, j]
            d += diff * diff
        if d < best_d:
            best_d = d
            best = i
    if not best_d < np.inf:
        return -1
    return best


# -- numpy references -----------------------------------------------------------------------------------
def _squared_distances(W: np.ndarray, x: np.ndarray) -> np.ndarray:
    diff = x[None, :] - W
    squared: np.ndarray = np.einsum("ij,ij->i", diff, diff)
    return squared


def _reference_rate(lr: float, step: int, total_steps: int) -> float:
    return lr * (1.0 - step / total_steps) if total_steps > 0 else lr


def lvq1_reference(
    W: np.ndarray,
    proto_label: np.ndarray,
    X: np.ndarray,
    y: np.ndarray,
    orders: np.ndarray,
    lr: float,
    first_step: int,
    total_steps: int,
) -> None:
    """numpy definition of :func:`lvq1_train` (same arithmetic, per-sample Python loop)."""
    n = first_step
    for order in orders:
        for k in order:
            rate = _reference_rate(lr, n, total_steps)
            n += 1
            i = int(np.argmin(_squared_distances(W, X[k])))
            step = rate if proto_label[i] == y[k] else -rate
            W[i] += step * (X[k] - W[i])


def olvq1_reference(
    W: np.ndarray,
    proto_label: np.ndarray,
    X: np.ndarray,
    y: np.ndarray,
    orders: np.ndarray,
    lr: float,
    first_step: int,
    total_steps: int,
    alpha: np.ndarray,
) -> None:
    """numpy definition of :func:`olvq1_train`."""
    n = first_step
    for order in orders:
        for k in order:
            cap = _reference_rate(lr, n, total_steps)
            n += 1
            i = int(np.argmin(_squared_distances(W, X[k])))
            right = bool(proto_label[i] == y[k])
            a = min(alpha[i], cap)
            W[i] += (a if right else -a) * (X[k] - W[i])
            if right:
                a = a / (1.0 + a)
            elif a * (1.0 + cap) >= cap:
                a = cap
            else:
                a = a / (1.0 - a)
            alpha[i] = min(a, cap)


def glvq_reference(
    W: np.ndarray,
    proto_label: np.ndarray,
    X: np.ndarray,
    y: np.ndarray,
    orders: np.ndarray,
    lr: float,
    first_step: int,
    total_steps: int,
    scale2: float,
    beta: float,
) -> None:
    """numpy definition of :func:`glvq_train`."""
    n = first_step
    for order in orders:
        for k in order:
            rate = _reference_rate(lr, n, total_steps) * scale2
            n += 1
            d = _squared_distances(W, X[k])
            own = proto_label == y[k]
            if not own.any() or own.all():
                continue
            plus = int(np.flatnonzero(own)[np.argmin(d[own])])
            minus = int(np.flatnonzero(~own)[np.argmin(d[~own])])
            total = d[plus] + d[minus]
            if total <= 0.0:
                continue
            sigma = 1.0 / (1.0 + np.exp(-beta * (d[plus] - d[minus]) / total))
            slope = 4.0 * sigma * (1.0 - sigma)
            g_plus = min(4.0 * rate * slope * d[minus] / (total * total), 1.0)
            g_minus = min(4.0 * rate * slope * d[plus] / (total * total), 1.0)
            W[plus] += g_plus * (X[k] - W[plus])
            W[minus] -= g_minus * (X[k] - W[minus])


def lvq21_reference(
    W: np.ndarray,
    proto_label: np.ndarray,
    X: np.ndarray,
    y: np.ndarray,
    orders: np.ndarray,
    lr: float,
    threshold: float,
) -> None:
    """numpy definition of :func:`lvq21_train`."""
    if W.shape[0] < 2:
        return
    for order in orders:
        for k in order:
            d = _squared_distances(W, X[k])
            i1, i2 = (int(i) for i in np.argsort(d, kind="stable")[:2])
            if proto_label[i1] == proto_label[i2] or y[k] not in (proto_label[i1], proto_label[i2]):
                continue
            good, bad = (i1, i2) if proto_label[i1] == y[k] else (i2, i1)
            ratio = np.sqrt(d[i1] / d[i2]) if d[i2] > 0.0 else 1.0
            if ratio <= threshold:
                continue
            W[good] += lr * (X[k] - W[good])
            W[bad] += -lr * (X[k] - W[bad])

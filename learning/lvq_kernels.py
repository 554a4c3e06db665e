"""Inner loops of LVQ training and single-sample recall, compiled with numba, and their numpy references.

Kohonen's rules update one prototype per sample in a data-dependent order, so they cannot be vectorised
over samples; a per-sample Python loop costs ~3 s for 100 epochs of 5400 samples, the compiled loop
~0.1 s. The ``*_reference`` functions are plain numpy with the same arithmetic, used in the tests to check
the compiled loops (and readable as the definition of the rules).

Conventions: ``W`` (S1, d) float64 prototypes, updated in place; ``proto_label`` (S1,) int64 class index of
each prototype; ``X`` (n, d) float64 samples; ``y`` (n,) int64 class index; ``orders`` (E, n) int64, one
presentation order per epoch. Distances are Euclidean; ties go to the lower prototype index (MATLAB ``compet``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _nearest(W, x):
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
def lvq1_train(W, proto_label, X, y, orders, lr):
    """LVQ1 (paper eq. 1, MATLAB ``learnlv1``): the winner moves by ±lr·(p − w), + if its class is right."""
    for e in range(orders.shape[0]):
        for t in range(orders.shape[1]):
            k = orders[e, t]
            i = _nearest(W, X[k])
            step = lr if proto_label[i] == y[k] else -lr
            for j in range(W.shape[1]):
                W[i, j] += step * (X[k, j] - W[i, j])


@njit(cache=True, nogil=True)
def lvq21_train(W, proto_label, X, y, orders, lr, threshold):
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
def nearest_one(W, x, mean, scale):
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


def _squared_distances(W: np.ndarray, x: np.ndarray) -> np.ndarray:
    diff = x[None, :] - W
    return np.einsum("ij,ij->i", diff, diff)


def lvq1_reference(W, proto_label, X, y, orders, lr) -> None:
    """numpy definition of :func:`lvq1_train` (same arithmetic, per-sample Python loop)."""
    for order in orders:
        for k in order:
            i = int(np.argmin(_squared_distances(W, X[k])))
            step = lr if proto_label[i] == y[k] else -lr
            W[i] += step * (X[k] - W[i])


def lvq21_reference(W, proto_label, X, y, orders, lr, threshold) -> None:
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

"""Kohonen LVQ network of the paper (Section 3.2), as MATLAB ``newlvq`` / ``learnlv1`` / ``trainr`` build it.

A competitive layer ``W1`` (S1 prototypes × d features) and a fixed linear layer ``W2`` (S2 classes × S1,
one 1 per column): the output is the class of the nearest prototype. Neurons are given to classes as
``newlvq`` does, ``indices = [0, floor(cumsum(PC) · S1)]`` (class i owns neurons indices[i]..indices[i+1]−1),
with PC the class shares of the targets unless given; for S1 = 30 and 18 equal shares, 6 classes get one
neuron and 12 get two. Training runs ``max_epochs`` epochs, each over a fresh random order of the samples
(``trainr``), of one rule (``algorithm``), optionally followed by ``lvq2_epochs`` of textbook LVQ2.1:

- ``"lvq1"``: the paper's eq. (1), MATLAB ``learnlv1``; with ``lr_schedule="constant"`` it is the MATLAB
  default. On overlapping classes it diverges: a wrong winner is pushed away by (1 + lr) of its distance,
  and a prototype out of the data keeps winning the samples nobody nearer claims, so it grows
  geometrically (:mod:`learning.lvq_kernels`).
- ``"olvq1"``: Kohonen's optimized-learning-rate LVQ1, one step size per prototype (``step_sizes_``).
- ``"glvq"`` (default): generalized LVQ (Sato & Yamada 1996), gradient descent on the relative distance
  difference; the repulsion of a wrong prototype fades with its distance, so it cannot run away.

Units: the features are whatever ``X`` holds (here N and N·m, :data:`learning.features.FEATURE_NAMES`).
With ``standardize=True`` the model works in the standardized space z = (x − mean_) / scale_, and
``prototypes_`` are stored in that space.
"""

from __future__ import annotations

from collections.abc import Iterator
from numbers import Integral, Real

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from learning import lvq_kernels
from learning.errors import InvalidInputError

INITS: tuple[str, ...] = ("class_samples", "midpoint")
ALGORITHMS: tuple[str, ...] = ("glvq", "lvq1", "olvq1")
#: ``constant``: MATLAB's fixed rate; ``linear``: decreasing linearly to zero over the ``max_epochs`` epochs.
LR_SCHEDULES: tuple[str, ...] = ("constant", "linear")
#: ``class_samples`` init: a neuron starts at its class mean moved this fraction of the way toward one
#: random sample of the class, so neurons sharing a class start apart but inside the class.
INIT_SAMPLE_FRACTION = 0.5
# Orders for this many samples × epochs are drawn at once, which bounds memory on big datasets.
_ORDER_CHUNK = 2_000_000
# Rows per block of batch recall (block × S1 × d temporaries).
_PREDICT_CHUNK = 8192
# Beyond this the sigmoid is a step and exp(−β·μ) overflows for μ near −1.
_MAX_BETA = 500.0
# Exact shares like k/18 make floor(cumsum · S1) land a hair below an integer without this tolerance.
_SHARE_EPS = 1e-9


def allocate_neurons(shares: np.ndarray, n_prototypes: int) -> np.ndarray:
    """Neurons per class from class shares PC, as ``newlvq``: ``diff([0, floor(cumsum(PC) · S1)])``.

    When a class's share is too small to reach one neuron, it takes one from the class holding the most
    neurons above its exact share PC·S1 (lowest index on ties), repeated until every class has one; this
    leaves the MATLAB layout untouched whenever it already gives each class a neuron.
    Raises :class:`InvalidInputError` when ``n_prototypes`` is smaller than the number of classes.
    """
    pc = np.asarray(shares, dtype=np.float64)
    n_classes = pc.size
    if n_prototypes < n_classes:
        raise InvalidInputError(
            "n_prototypes", f"{n_prototypes} neurons cannot cover {n_classes} classes", allowed=f">= {n_classes}"
        )
    pc = pc / pc.sum()
    cum = np.cumsum(pc)
    cum[-1] = 1.0
    indices = np.concatenate([[0], np.floor(cum * n_prototypes + _SHARE_EPS).astype(np.int64)])
    counts = np.diff(indices)
    exact = pc * n_prototypes
    while np.any(counts == 0):
        empty = np.flatnonzero(counts == 0)
        taker = int(empty[np.argmax(pc[empty])])
        surplus = np.where(counts >= 2, counts - exact, -np.inf)
        donor = int(np.argmax(surplus))
        counts[donor] -= 1
        counts[taker] += 1
    return counts


class LVQClassifier(ClassifierMixin, BaseEstimator):  # type: ignore[misc]  # scikit-learn ships no type hints
    """LVQ network (paper eq. 1 and its stable variants) with optional LVQ2.1 fine-tuning and standardization.

    Parameters
    ----------
    n_prototypes : S1, competitive neurons (paper: 30).
    learning_rate : λ of eq. (1), in (0, 1] (paper: 0.01): the step at the first presentation; for
        ``olvq1`` the ceiling of every prototype's step size; for ``glvq`` relative to the training data's
        total variance (so it has no unit and rescaling the features rescales the fit).
    max_epochs : epochs of ``algorithm``, each a fresh random order of all samples (``trainr`` default 100).
    algorithm : ``"glvq"`` (default), ``"lvq1"`` (MATLAB ``learnlv1``) or ``"olvq1"`` (module docstring).
    lr_schedule : ``"linear"`` (default, the rate falls linearly to zero over ``max_epochs``) or
        ``"constant"`` (MATLAB). ``algorithm="lvq1", lr_schedule="constant"`` is the paper's MATLAB network.
    glvq_beta : steepness β in [0, 500] of GLVQ's sigmoid f(μ) (0: f(μ) = μ); a large β gives little
        weight to samples deep inside another class (ambiguous or outlying ones).
    init : ``"class_samples"`` (default) starts each neuron at its class mean moved half-way toward a random
        sample of that class; ``"midpoint"`` (MATLAB) starts all neurons at the centre of the input ranges.
        Midpoint neurons are identical, so the first one wins every tie and the others start dead; it cost
        ~10 accuracy points in the LVQ note's test and ~30 on the synthetic data of ``tests/learning``,
        hence the class-sample default.
    lvq2_epochs : textbook LVQ2.1 epochs run after the ``max_epochs`` (0 = none). Kohonen's rule, not
        MATLAB ``learnlv2``, which also updates same-class pairs and degrades with epochs. Keep it short: on the benchmark's
        stretched data 10 epochs gain ~1 point over LVQ1 alone, 30 epochs lose ~13.
    lvq2_window : relative window w of LVQ2.1; a pair is updated when d1/d2 > (1 − w)/(1 + w).
    standardize : fit per-feature mean_/scale_ on the training data and work on (x − mean_)/scale_.
    class_shares : PC, one positive share per class in ``classes_`` order (normalised to sum 1); default the
        class frequencies of ``y``.
    random_state : None, int seed or ``numpy.random.Generator`` for the init and the epoch orders.

    Attributes
    ----------
    classes_ (S2,), prototypes_ (S1, d) W1, prototype_classes_ (S1,) class of each neuron, W2_ (S2, S1) 0/1,
    n_features_in_, n_iter_ (epochs run), mean_ / scale_ (d,) only when ``standardize``,
    step_sizes_ (S1,) final OLVQ1 step sizes in (0, learning_rate] only when ``algorithm="olvq1"``.
    """

    def __init__(
        self,
        n_prototypes: int = 30,
        learning_rate: float = 0.01,
        max_epochs: int = 100,
        algorithm: str = "glvq",
        lr_schedule: str = "linear",
        glvq_beta: float = 10.0,
        init: str = "class_samples",
        lvq2_epochs: int = 0,
        lvq2_window: float = 0.25,
        standardize: bool = False,
        class_shares: ArrayLike | None = None,
        random_state: int | np.random.Generator | None = None,
    ) -> None:
        self.n_prototypes = n_prototypes
        self.learning_rate = learning_rate
        self.max_epochs = max_epochs
        self.algorithm = algorithm
        self.lr_schedule = lr_schedule
        self.glvq_beta = glvq_beta
        self.init = init
        self.lvq2_epochs = lvq2_epochs
        self.lvq2_window = lvq2_window
        self.standardize = standardize
        self.class_shares = class_shares
        self.random_state = random_state

    # -- parameters ---------------------------------------------------------------------------------
    def _check_params(self) -> None:
        def integer(name: str, low: int) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, Integral) or value < low:
                raise InvalidInputError(name, f"{value!r} is invalid", allowed=f"integer >= {low}")

        integer("n_prototypes", 1)
        integer("max_epochs", 0)
        integer("lvq2_epochs", 0)
        lr = self.learning_rate
        if isinstance(lr, bool) or not isinstance(lr, Real) or not 0.0 < lr <= 1.0:
            raise InvalidInputError("learning_rate", f"{lr!r} is invalid", allowed="0 < learning_rate <= 1")
        w = self.lvq2_window
        if isinstance(w, bool) or not isinstance(w, Real) or not 0.0 < w < 1.0:
            raise InvalidInputError("lvq2_window", f"{w!r} is invalid", allowed="0 < lvq2_window < 1")
        beta = self.glvq_beta
        if isinstance(beta, bool) or not isinstance(beta, Real) or not 0.0 <= beta <= _MAX_BETA:
            raise InvalidInputError("glvq_beta", f"{beta!r} is invalid", allowed=f"0 <= glvq_beta <= {_MAX_BETA:g}")
        if self.algorithm not in ALGORITHMS:
            raise InvalidInputError(
                "algorithm", f"{self.algorithm!r} is not an algorithm", allowed=", ".join(ALGORITHMS)
            )
        if self.lr_schedule not in LR_SCHEDULES:
            raise InvalidInputError(
                "lr_schedule", f"{self.lr_schedule!r} is not a schedule", allowed=", ".join(LR_SCHEDULES)
            )
        if self.init not in INITS:
            raise InvalidInputError("init", f"{self.init!r} is not an init", allowed=", ".join(INITS))
        if not isinstance(self.standardize, (bool, np.bool_)):
            raise InvalidInputError("standardize", f"{self.standardize!r} is not a bool", allowed="True, False")
        rs = self.random_state
        seed_ok = isinstance(rs, Integral) and not isinstance(rs, bool) and rs >= 0
        if not (rs is None or isinstance(rs, np.random.Generator) or seed_ok):
            raise InvalidInputError(
                "random_state",
                f"{rs!r} is invalid",
                allowed="None, int >= 0 or numpy.random.Generator",
            )

    def _shares(self, counts: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        if self.class_shares is None:
            frequencies: npt.NDArray[np.float64] = counts / counts.sum()
            return frequencies
        try:
            pc = np.asarray(self.class_shares, dtype=np.float64)
        except (TypeError, ValueError):
            pc = np.full(0, np.nan)
        if pc.shape != counts.shape or not np.all(np.isfinite(pc)) or np.any(pc <= 0):
            raise InvalidInputError(
                "class_shares",
                f"must be {counts.size} positive finite shares, got {self.class_shares!r}",
                allowed="one share > 0 per class in classes_ order",
            )
        shares: npt.NDArray[np.float64] = pc / pc.sum()
        return shares

    # -- training -------------------------------------------------------------------------------------
    def _initial_prototypes(
        self,
        Z: npt.NDArray[np.float64],
        y_idx: npt.NDArray[np.int64],
        proto_idx: npt.NDArray[np.int64],
        rng: np.random.Generator,
    ) -> npt.NDArray[np.float64]:
        if self.init == "midpoint":
            centre = 0.5 * (Z.min(axis=0) + Z.max(axis=0))
            return np.tile(centre, (proto_idx.size, 1))
        W = np.empty((proto_idx.size, Z.shape[1]), dtype=np.float64)
        for c in np.unique(proto_idx):
            members = Z[y_idx == c]
            rows = np.flatnonzero(proto_idx == c)
            picks = members[rng.integers(0, members.shape[0], size=rows.size)]
            mean = members.mean(axis=0)
            W[rows] = mean + INIT_SAMPLE_FRACTION * (picks - mean)
        return W

    @staticmethod
    def _epoch_orders(rng: np.random.Generator, n_samples: int, n_epochs: int) -> Iterator[npt.NDArray[np.int64]]:
        """Yield (e, n) blocks of per-epoch permutations of range(n_samples), ``n_epochs`` rows in all."""
        per_block = max(1, _ORDER_CHUNK // max(n_samples, 1))
        base = np.arange(n_samples, dtype=np.int64)
        done = 0
        while done < n_epochs:
            rows = min(per_block, n_epochs - done)
            yield rng.permuted(np.tile(base, (rows, 1)), axis=1)
            done += rows

    def fit(self, X: ArrayLike, y: ArrayLike) -> LVQClassifier:
        """Fit W1 on (n, d) ``X`` and class labels ``y``; returns ``self``."""
        self._check_params()
        X_train: np.ndarray
        X_train, y_train = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y_train)
        self.classes_, y_idx = np.unique(y_train, return_inverse=True)
        y_idx = y_idx.astype(np.int64)
        shares = self._shares(np.bincount(y_idx, minlength=self.classes_.size).astype(np.float64))
        per_class = allocate_neurons(shares, self.n_prototypes)
        proto_idx = np.repeat(np.arange(self.classes_.size, dtype=np.int64), per_class)
        rng = np.random.default_rng(self.random_state)

        if self.standardize:
            self.mean_ = X_train.mean(axis=0)
            scale = X_train.std(axis=0)
            self.scale_ = np.where(scale > np.finfo(np.float64).tiny, scale, 1.0)
            Z = (X_train - self.mean_) / self.scale_
        else:
            for name in ("mean_", "scale_"):
                self.__dict__.pop(name, None)
            Z = np.ascontiguousarray(X_train)

        W = self._initial_prototypes(Z, y_idx, proto_idx, rng)
        self._train(W, proto_idx, Z, y_idx, rng)
        threshold = (1.0 - self.lvq2_window) / (1.0 + self.lvq2_window)
        for orders in self._epoch_orders(rng, Z.shape[0], self.lvq2_epochs):
            lvq_kernels.lvq21_train(W, proto_idx, Z, y_idx, orders, float(self.learning_rate), threshold)

        self.prototypes_ = W
        self.prototype_classes_ = self.classes_[proto_idx]
        self.W2_ = one_hot_layer(proto_idx, self.classes_.size)
        self.n_iter_ = int(self.max_epochs + self.lvq2_epochs)
        return self

    def _train(
        self, W: np.ndarray, proto_idx: np.ndarray, Z: np.ndarray, y_idx: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Run ``max_epochs`` of ``algorithm`` on W in place (one learning-rate schedule over all epochs)."""
        lr = float(self.learning_rate)
        total_steps = self.max_epochs * Z.shape[0] if self.lr_schedule == "linear" else 0
        alpha = np.full(W.shape[0], lr)
        variance = float(Z.var(axis=0).sum())
        scale2 = variance if variance > np.finfo(np.float64).tiny else 1.0
        step = 0
        for orders in self._epoch_orders(rng, Z.shape[0], self.max_epochs):
            if self.algorithm == "lvq1":
                lvq_kernels.lvq1_train(W, proto_idx, Z, y_idx, orders, lr, step, total_steps)
            elif self.algorithm == "olvq1":
                lvq_kernels.olvq1_train(W, proto_idx, Z, y_idx, orders, lr, step, total_steps, alpha)
            else:
                beta = float(self.glvq_beta)
                lvq_kernels.glvq_train(W, proto_idx, Z, y_idx, orders, lr, step, total_steps, scale2, beta)
            step += orders.size
        if self.algorithm == "olvq1":
            self.step_sizes_ = alpha
        else:
            self.__dict__.pop("step_sizes_", None)

    # -- recall ----------------------------------------------------------------------------------------
    def _transform(self, X: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        if getattr(self, "mean_", None) is not None:
            standardized: npt.NDArray[np.float64] = (X - self.mean_) / self.scale_
            return standardized
        return X

    def _class_distances(self, X: ArrayLike) -> npt.NDArray[np.float64]:
        """(n, S2) Euclidean distance from each sample to the nearest prototype of each class."""
        check_is_fitted(self, ("prototypes_", "W2_"))
        checked: npt.NDArray[np.float64] = validate_data(self, X, dtype=np.float64, reset=False)
        Z = self._transform(checked)
        W = self.prototypes_
        owner = self.W2_.astype(bool)
        out = np.empty((Z.shape[0], owner.shape[0]), dtype=np.float64)
        # Differences, not the |x|² − 2x·w + |w|² expansion, which cancels badly for large forces and would
        # then disagree with predict_one on near ties.
        for start in range(0, Z.shape[0], _PREDICT_CHUNK):
            block = Z[start : start + _PREDICT_CHUNK, None, :] - W[None, :, :]
            sq = np.einsum("nsd,nsd->ns", block, block)
            for c in range(owner.shape[0]):
                out[start : start + _PREDICT_CHUNK, c] = sq[:, owner[c]].min(axis=1)
        return np.sqrt(out)

    def decision_function(self, X: ArrayLike) -> npt.NDArray[np.float64]:
        """Distance scores: (n, S2) ``−d_class`` for S2 > 2; for two classes (n,) ``d_0 − d_1``, > 0 → classes_[1].

        ``d_class`` is the Euclidean distance to the class's nearest prototype, so argmax agrees with predict.
        """
        d = self._class_distances(X)
        if d.shape[1] == 2:
            return d[:, 0] - d[:, 1]
        return -d

    def predict(self, X: ArrayLike) -> np.ndarray:
        """Class of the nearest prototype for each row of (n, d) ``X`` (ties to the lower class); dtype of ``classes_``."""
        d = self._class_distances(X)
        predicted: np.ndarray = self.classes_[np.argmin(d, axis=1)]
        return predicted

    def predict_one(self, x: ArrayLike) -> int | float | str:
        """Class of one (d,) feature vector, for the control loop: no scikit-learn validation (< 10 µs).

        Accepts a float64 (d,) array fast, anything array-like more slowly. Raises
        :class:`InvalidInputError` on a wrong shape or a non-finite value.
        """
        recall = self.__dict__.get("_recall")
        if recall is None or recall[0] is not self.__dict__.get("prototypes_"):
            recall = self._build_recall()
        W, mean, scale, labels = recall
        if type(x) is not np.ndarray or x.dtype != np.float64:
            x = np.asarray(x, dtype=np.float64)
        if x.shape != (W.shape[1],):
            raise InvalidInputError("x", f"must have shape ({W.shape[1]},), got {x.shape}")
        i = lvq_kernels.nearest_one(W, x, mean, scale)
        if i < 0:
            raise InvalidInputError("x", "is not finite", allowed="finite feature values")
        return labels[i]

    def _build_recall(
        self,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], list[int | float | str]]:
        """(W, mean, scale, labels) that :meth:`predict_one` reads, cached until ``prototypes_`` changes."""
        check_is_fitted(self, ("prototypes_", "prototype_classes_"))
        W = self.prototypes_
        d = W.shape[1]
        mean = getattr(self, "mean_", None)
        scale = getattr(self, "scale_", None)
        mean = np.zeros(d) if mean is None else np.ascontiguousarray(mean, dtype=np.float64)
        scale = np.ones(d) if scale is None else np.ascontiguousarray(scale, dtype=np.float64)
        recall = (W, mean, scale, self.prototype_classes_.tolist())
        self.__dict__["_recall"] = recall
        return recall


def one_hot_layer(proto_idx: npt.NDArray[np.int64], n_classes: int) -> npt.NDArray[np.float64]:
    """W2 (S2, S1): ``W2[c, i] = 1`` when neuron i belongs to class index c."""
    W2 = np.zeros((n_classes, proto_idx.size), dtype=np.float64)
    W2[proto_idx, np.arange(proto_idx.size)] = 1.0
    return W2

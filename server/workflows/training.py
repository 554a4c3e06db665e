"""Train the LVQ contact-state classifier on one or more datasets (paper Section 3.3: 30 neurons, lr 0.01).

Samples the label audit flagged (the operator's motion contradicted the case) are left out by default.
The metrics come from a hold-out of whole takes (``validation_fraction`` of each class's takes) fitted
first; the returned model is then refitted on all kept samples, so its metrics are an honest estimate of
the model's accuracy on takes it has not seen. Windows of one take are strongly correlated, so a
per-sample split would score the model on near-copies of its training samples. Datasets without take ids
(:data:`learning.dataset.NO_TAKE`) are split in blocks of ``FALLBACK_TAKE_SAMPLES`` consecutive samples of
a recording instead; ``metrics["validation_split"]`` says which.

The default learner (GLVQ with a linearly decaying rate, :class:`learning.lvq.LVQClassifier`) does not
degrade with epochs, so the asked epochs are trained. ``select_epochs`` still picks the best of
``EPOCH_CANDIDATES`` on the hold-out, for the MATLAB ``learnlv1`` network, whose prototypes run away on
overlapping classes; the result records both the asked and the chosen epochs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from learning.dataset import NO_TAKE, Dataset
from learning.errors import InvalidInputError
from learning.lvq import LVQClassifier
from learning.metrics import accuracy, axis_accuracy, confusion_matrix, per_class_recall
from learning.model_file import MAX_PROTOTYPES
from server.workflows.seeds import MAX_SEED
from sim.discrete_event import Classifier

#: Epoch counts tried on the hold-out when ``select_epochs`` is on.
EPOCH_CANDIDATES = (1, 2, 5, 10, 20, 50, 100)
#: Consecutive samples (2 s of 15 Hz windows) of a recording held out together when takes were not recorded;
#: short recordings are cut into at least ``FALLBACK_MIN_BLOCKS`` blocks so that one can be held out.
FALLBACK_TAKE_SAMPLES = 30
FALLBACK_MIN_BLOCKS = 5


@dataclass(frozen=True)
class TrainResult:
    """The fitted model and its metrics.

    ``metrics``: ``accuracy`` and ``axis_accuracy`` (``x``, ``z``, ``roll`` sign) on the held-out takes,
    ``confusion`` 18×18 rows = true, ``per_class_recall``, ``n_train``, ``n_validation``,
    ``n_validation_takes``, ``validation_split``, ``n_excluded_flagged``, ``train_accuracy``,
    ``epoch_scores`` (with ``select_epochs``) and ``params``.
    ``epochs_asked``: the epochs requested; ``epochs_chosen``: the epochs the returned model was trained for
    (equal unless ``select_epochs`` picked fewer).
    """

    model: LVQClassifier
    metrics: dict[str, Any]
    epochs_asked: int
    epochs_chosen: int


def _take_groups(data: Dataset) -> tuple[np.ndarray, str]:
    """(n,) group id per sample and the split kind: ``"take"``; ``"time_block"`` when no take is known
    (blocks of ``FALLBACK_TAKE_SAMPLES`` in time order per recording, smaller for recordings shorter than
    ``FALLBACK_MIN_BLOCKS`` blocks); ``"take+time_block"`` when mixed."""
    groups = data.take_groups()
    unknown = np.asarray(data.take) == NO_TAKE
    if not unknown.any():
        return groups, "take"
    order = np.lexsort((data.time_s, groups))  # by recording, then time within it
    position = np.empty(len(data), dtype=np.int64)
    for g in np.unique(groups[unknown]):
        rows = order[groups[order] == g]
        size = max(1, min(FALLBACK_TAKE_SAMPLES, rows.size // FALLBACK_MIN_BLOCKS))
        position[rows] = np.arange(rows.size) // size
    block = np.where(unknown, position, 0)
    _, split = np.unique(np.stack([groups, block, unknown]), axis=1, return_inverse=True)
    return split.ravel().astype(np.int64), "time_block" if unknown.all() else "take+time_block"


def _holdout(y: np.ndarray, groups: np.ndarray, fraction: float, rng: np.random.Generator) -> np.ndarray:
    """Boolean validation mask of whole groups: per class, ``fraction`` of the groups whose majority is that
    class (at least one when the class has more than one group, never all of them)."""
    ids, inverse = np.unique(groups, return_inverse=True)
    inverse = inverse.ravel()
    labels = np.unique(y)
    counts = np.zeros((ids.size, labels.size), dtype=np.int64)
    np.add.at(counts, (inverse, np.searchsorted(labels, y)), 1)
    majority = np.argmax(counts, axis=1)
    chosen = np.zeros(ids.size, dtype=bool)
    for c in range(labels.size):
        members = np.flatnonzero(majority == c)
        if members.size > 1:
            n_take = min(max(int(round(fraction * members.size)), 1), members.size - 1)
            chosen[rng.choice(members, size=n_take, replace=False)] = True
    return chosen[inverse]


def _scores(y: np.ndarray, pred: np.ndarray) -> dict[str, Any]:
    return {
        "accuracy": float(accuracy(y, pred)),
        "axis_accuracy": axis_accuracy(y, pred),
        "confusion": np.asarray(confusion_matrix(y, pred)).tolist(),
        "per_class_recall": np.asarray(per_class_recall(y, pred)).tolist(),
    }


def _check_prototypes(n_prototypes: int, n_samples: int) -> None:
    """More neurons than the model loader accepts, or than samples to place them on, give a model nobody can
    use; raises :class:`InvalidInputError` (``n_prototypes``). Other values are LVQClassifier's to check."""
    limit = min(MAX_PROTOTYPES, n_samples)
    if isinstance(n_prototypes, int) and n_prototypes > limit:
        raise InvalidInputError(
            "n_prototypes",
            f"{n_prototypes} is more than {limit} ({n_samples} unflagged samples, model files hold <= {MAX_PROTOTYPES})",
            allowed=f"<= {limit}",
        )


def train_model(
    datasets: Sequence[Dataset],
    *,
    n_prototypes: int = 30,
    learning_rate: float = 0.01,
    epochs: int = 100,
    seed: int = 0,
    on_progress: Callable[[float, str], None] | None = None,
    exclude_flagged: bool = True,
    validation_fraction: float = 0.2,
    standardize: bool = False,
    lvq2_epochs: int = 0,
    algorithm: str = "glvq",
    lr_schedule: str = "linear",
    select_epochs: bool = False,
) -> TrainResult:
    """Fit an :class:`LVQClassifier` on the concatenated ``datasets``.

    ``algorithm`` / ``lr_schedule`` as :class:`LVQClassifier` (``"lvq1"`` / ``"constant"`` is MATLAB's
    network). ``on_progress(fraction, message)`` is called between stages (validation fits, final fit).
    Raises :class:`InvalidInputError` for no datasets, no unflagged samples, ``validation_fraction``
    outside [0, 1), or ``n_prototypes`` above the unflagged samples or ``learning.model_file.MAX_PROTOTYPES``.
    """
    if not datasets:
        raise InvalidInputError("datasets", "is empty", allowed="at least one Dataset")
    if not 0.0 <= validation_fraction < 1.0:
        raise InvalidInputError("validation_fraction", f"{validation_fraction} is out of range", allowed="[0, 1)")
    data = Dataset.concat(list(datasets)) if len(datasets) > 1 else datasets[0]
    keep = ~data.flagged if exclude_flagged else np.ones(len(data), dtype=bool)
    if not keep.any():
        raise InvalidInputError("datasets", "have no unflagged samples", allowed="at least one sample")
    data = data.subset(keep)
    X, y = data.X, data.y
    _check_prototypes(n_prototypes, len(y))
    rng = np.random.default_rng(seed)

    seed_fit = int(rng.integers(MAX_SEED))

    def make(n_epochs: int) -> LVQClassifier:
        return LVQClassifier(
            n_prototypes=n_prototypes,
            learning_rate=learning_rate,
            max_epochs=n_epochs,
            algorithm=algorithm,
            lr_schedule=lr_schedule,
            standardize=standardize,
            lvq2_epochs=lvq2_epochs,
            random_state=seed_fit,
        )

    metrics: dict[str, Any] = {"n_excluded_flagged": int((~keep).sum()), "n_samples": int(len(y))}
    chosen = epochs
    groups, split_kind = _take_groups(data)
    val = _holdout(y, groups, validation_fraction, rng) if validation_fraction > 0 else np.zeros(len(y), dtype=bool)
    if val.any():
        candidates = [e for e in EPOCH_CANDIDATES if e < epochs] + [epochs] if select_epochs else [epochs]
        scores = {}
        for i, n_epochs in enumerate(candidates):
            if on_progress:
                on_progress(0.8 * i / len(candidates), f"fitting {n_epochs} epochs on the training takes")
            fitted = make(n_epochs).fit(X[~val], y[~val])
            scores[n_epochs] = (float(accuracy(y[val], fitted.predict(X[val]))), fitted)
        chosen = max(scores, key=lambda e: (scores[e][0], e))
        if select_epochs:
            metrics["epoch_scores"] = {str(e): v[0] for e, v in scores.items()}
        metrics.update(_scores(y[val], scores[chosen][1].predict(X[val])))
        metrics.update(
            {
                "n_train": int((~val).sum()),
                "n_validation": int(val.sum()),
                "n_validation_takes": int(np.unique(groups[val]).size),
                "validation_split": split_kind,
            }
        )
    if on_progress:
        on_progress(0.8, "fitting on all samples")
    model = make(chosen).fit(X, y)
    train_pred = model.predict(X)
    metrics["train_accuracy"] = float(accuracy(y, train_pred))
    if not val.any():  # asked for none, or no class has two takes to spare one
        metrics.update(_scores(y, train_pred))
        metrics.update({"n_train": int(len(y)), "n_validation": 0, "n_validation_takes": 0, "validation_split": "none"})
    metrics["params"] = {
        "n_prototypes": n_prototypes,
        "learning_rate": learning_rate,
        "epochs": epochs,
        "seed": seed,
        "exclude_flagged": exclude_flagged,
        "standardize": standardize,
        "lvq2_epochs": lvq2_epochs,
        "algorithm": algorithm,
        "lr_schedule": lr_schedule,
        "select_epochs": select_epochs,
        "epochs_selected": chosen,
    }
    if on_progress:
        on_progress(1.0, "done")
    return TrainResult(model=model, metrics=metrics, epochs_asked=epochs, epochs_chosen=chosen)


def evaluate(model: Classifier, dataset: Dataset, *, exclude_flagged: bool = True) -> dict[str, Any]:
    """Accuracy, per-axis accuracy and confusion of ``model`` on ``dataset`` (e.g. the A model on B's probe)."""
    keep = ~dataset.flagged if exclude_flagged else np.ones(len(dataset), dtype=bool)
    pred = model.predict(dataset.X[keep])
    return {**_scores(dataset.y[keep], pred), "n": int(keep.sum())}

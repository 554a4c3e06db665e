"""LVQ training and recall speed against sklearn-lvq's GLVQ, with 1-NN accuracy as the ceiling.

    .venv/bin/python -m benchmarks.bench_lvq [--repeats N] [--seed S] [--json]

Data are synthetic but shaped like the paper's (Section 3.3): 5 features (Fx, Fy, Fz [N], Mx, Mz [N·m]),
18 classes, 300 samples per class (5400) for training and as many held out. Each class has a wrench
direction from its motion signs (lateral force along Dx, vertical along Dz, insertion resistance growing
with misalignment, moments from Dz/Dx and the sleeve-roll sign Dφ), a per-sample magnitude factor
(log-normal) and Gaussian sensor noise; everything is seeded.

Timings are medians over ``--repeats`` runs in this process. Our first fit (numba cache load or compile)
is excluded from the median and reported as ``warmup_fit_s``; ``compile_s`` is the time to compile all
LVQ kernels from scratch (fresh interpreter, empty numba cache). Output is one JSON document on stdout.

``ours_lvq1`` is the MATLAB network (``algorithm="lvq1"``, constant rate) and carries the speed targets;
``ours_glvq`` is the default learner (GLVQ, linearly decaying rate), measured on the same data in the
same run.

sklearn-lvq 1.1.1 does not run on NumPy 2 / SciPy >= 1.11 as shipped; :class:`_PatchedGlvq` fixes it here
only, without changing its algorithm: ``np.math`` (removed in NumPy 2.0; it was the stdlib ``math``
module) becomes ``math`` in ``phi``/``phi_prime``, and ``minimize`` gets the prototypes flattened to 1-D
``x0`` (SciPy >= 1.11 refuses 2-D) and reshaped back as sklearn-lvq itself does afterwards; its
``disp=False`` option is dropped because SciPy now warns that it is deprecated (display stays off).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from typing import Any, ParamSpec, TypedDict, TypeVar

import numpy as np
from scipy.optimize import minimize
from sklearn.neighbors import KNeighborsClassifier

from learning.classes import MOTIONS, N_CLASSES
from learning.lvq import LVQClassifier, allocate_neurons

T = TypeVar("T")
P = ParamSpec("P")
SAMPLES_PER_CLASS = 300


#: Gaussian noise sd of every feature (N or N·m) and log-normal sd of the per-sample magnitude factor.
#: "compact" classes suit one or two prototypes each; in "stretched" ones the magnitude spread elongates each
#: class along its direction, where a couple of LVQ1 prototypes fall a few points short of 1-NN.
class Scenario(TypedDict):
    noise_N: float
    magnitude_sd: float


class LearnerChoice(TypedDict):
    algorithm: str
    lr_schedule: str


SCENARIOS: dict[str, Scenario] = {
    "compact": {"noise_N": 0.9, "magnitude_sd": 0.1},
    "stretched": {"noise_N": 0.7, "magnitude_sd": 0.2},
}
LVQ2_EPOCHS = 10  # optional textbook LVQ2.1 fine-tuning after the 100 LVQ1 epochs, accuracy only
MATLAB: LearnerChoice = {"algorithm": "lvq1", "lr_schedule": "constant"}
TARGETS = {"fit_median_s": 0.5, "speedup_vs_glvq": 3.0, "accuracy_gap_points": 1.0, "predict_one_us": 10.0}


def synthetic_data(
    rng: np.random.Generator, *, noise_N: float, magnitude_sd: float, samples_per_class: int = SAMPLES_PER_CLASS
) -> tuple[np.ndarray, np.ndarray]:
    """(n, 5) features and (n,) labels 1..18 with class-dependent wrench directions (module docstring)."""
    m = MOTIONS.astype(np.float64)
    dx, dz, dphi = m[:, 0], m[:, 1], m[:, 2]
    centres = np.stack(
        [4.0 * dx, -8.0 - 1.5 * np.abs(dx) - 1.5 * np.abs(dz), 4.0 * dz, 2.0 * dz + 2.5 * dphi, 2.0 * dx - 1.5 * dphi],
        axis=1,
    )
    y = np.repeat(np.arange(1, N_CLASSES + 1, dtype=np.int64), samples_per_class)
    magnitude = rng.lognormal(0.0, magnitude_sd, size=(y.size, 1))
    X = centres[y - 1] * magnitude + rng.normal(0.0, noise_N, size=(y.size, 5))
    return X, y


def _load_glvq() -> type[Any]:
    """sklearn-lvq's GlvqModel with the two NumPy-2 / SciPy-1.11 shims of the module docstring."""
    from sklearn_lvq import GlvqModel

    class _PatchedGlvq(GlvqModel):  # type: ignore[misc]  # sklearn-lvq ships no type information
        w_: np.ndarray
        beta: float

        def phi(self, x: float) -> float:
            return 1 / (1 + math.exp(-self.beta * x))

        def phi_prime(self, x: float) -> float:
            return self.beta * math.exp(-self.beta * x) / (1 + math.exp(-self.beta * x)) ** 2

        def _optimize(self, x: np.ndarray, y: np.ndarray, random_state: Any) -> None:
            label_equals_prototype = self.c_w_ == y[np.newaxis].T
            res = minimize(
                fun=lambda vs: self._optfun(
                    variables=vs, training_data=x, label_equals_prototype=label_equals_prototype
                ),
                jac=lambda vs: self._optgrad(
                    variables=vs,
                    training_data=x,
                    label_equals_prototype=label_equals_prototype,
                    random_state=random_state,
                ),
                method="l-bfgs-b",
                x0=self.w_.ravel(),
                options={"gtol": self.gtol, "maxiter": self.max_iter},
            )
            self.w_ = res.x.reshape(self.w_.shape)
            self.n_iter_ = res.nit

    return _PatchedGlvq


def _timed(fn: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> tuple[float, T]:
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return time.perf_counter() - start, out


def _fit_lvq(X: np.ndarray, y: np.ndarray, **params: Any) -> LVQClassifier:
    """A new :class:`LVQClassifier` with ``params``, fitted (construction and fit are timed together)."""
    return LVQClassifier(**params).fit(X, y)


_COLD_FIT = """
import time
import numpy as np
from learning.lvq import LVQClassifier
X = np.random.default_rng(0).normal(size=(36, 5))
y = np.repeat(np.arange(1, 19), 2)
start = time.perf_counter()
for algorithm in ("glvq", "lvq1", "olvq1"):
    LVQClassifier(max_epochs=1, lvq2_epochs=1, algorithm=algorithm, random_state=0).fit(X, y).predict_one(X[0])
print(time.perf_counter() - start)
"""


def _compile_seconds() -> float:
    """Seconds to JIT-compile every LVQ kernel: a tiny fit + predict_one in a fresh interpreter whose numba
    cache directory is empty (the data are too small for the loops themselves to count)."""
    with tempfile.TemporaryDirectory() as cache_dir:
        out = subprocess.run(
            [sys.executable, "-c", _COLD_FIT],
            env={**os.environ, "NUMBA_CACHE_DIR": cache_dir},
            capture_output=True,
            text=True,
            check=True,
        )
    return float(out.stdout.strip().splitlines()[-1])


def _predict_one_us(model: LVQClassifier, X: np.ndarray) -> float:
    rows = [np.ascontiguousarray(x) for x in X]
    predict_one: Callable[[np.ndarray], object] = model.predict_one
    predict_one(rows[0])  # numba dispatch/cache load of the recall kernel stays out of the timing
    start = time.perf_counter()
    for x in rows:
        predict_one(x)
    return (time.perf_counter() - start) / len(rows) * 1e6


def _scenario(name: str, repeats: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    X_train, y_train = synthetic_data(rng, **SCENARIOS[name])
    X_test, y_test = synthetic_data(rng, **SCENARIOS[name])
    counts = allocate_neurons(np.full(N_CLASSES, 1.0 / N_CLASSES), 30)

    ours_s: list[float] = []
    ours_acc: list[float] = []
    one_us: list[float] = []
    batch_us: list[float] = []
    for r in range(repeats):
        seconds, model = _timed(_fit_lvq, X_train, y_train, random_state=seed + r, **MATLAB)
        ours_s.append(seconds)
        ours_acc.append(model.score(X_test, y_test))
        one_us.append(_predict_one_us(model, X_test))
        batch_s, _ = _timed(model.predict, X_test)
        batch_us.append(batch_s / len(X_test) * 1e6)

    tuned_acc = [
        LVQClassifier(random_state=seed + r, lvq2_epochs=LVQ2_EPOCHS, **MATLAB)
        .fit(X_train, y_train)
        .score(X_test, y_test)
        for r in range(repeats)
    ]

    glvq_ours_s: list[float] = []
    glvq_ours_acc: list[float] = []
    for r in range(repeats):
        seconds, model = _timed(_fit_lvq, X_train, y_train, random_state=seed + r)
        glvq_ours_s.append(seconds)
        glvq_ours_acc.append(model.score(X_test, y_test))

    glvq_cls = _load_glvq()
    glvq_s: list[float] = []
    glvq_acc: list[float] = []
    for r in range(repeats):
        glvq = glvq_cls(prototypes_per_class=counts, random_state=seed + r)
        seconds, _ = _timed(glvq.fit, X_train, y_train)
        glvq_s.append(seconds)
        glvq_acc.append(float(np.mean(glvq.predict(X_test) == y_test)))

    knn_acc = KNeighborsClassifier(n_neighbors=1).fit(X_train, y_train).score(X_test, y_test)
    fit_median = statistics.median(ours_s)
    glvq_median = statistics.median(glvq_s)
    gap_points = 100.0 * (statistics.median(glvq_acc) - statistics.median(ours_acc))
    one_median = statistics.median(one_us)
    return {
        "data": {
            "n_train": int(len(y_train)),
            "n_test": int(len(y_test)),
            "n_features": 5,
            "n_classes": N_CLASSES,
            **SCENARIOS[name],
        },
        "ours_lvq1": {
            "fit_s": ours_s,
            "fit_median_s": fit_median,
            "accuracy": ours_acc,
            "accuracy_median": statistics.median(ours_acc),
            "predict_one_us": one_us,
            "predict_one_median_us": one_median,
            "predict_batch_median_us_per_sample": statistics.median(batch_us),
        },
        "ours_glvq": {
            "fit_s": glvq_ours_s,
            "fit_median_s": statistics.median(glvq_ours_s),
            "accuracy": glvq_ours_acc,
            "accuracy_median": statistics.median(glvq_ours_acc),
        },
        "ours_lvq1_then_lvq21": {
            "lvq2_epochs": LVQ2_EPOCHS,
            "accuracy": tuned_acc,
            "accuracy_median": statistics.median(tuned_acc),
        },
        "sklearn_lvq_glvq": {
            "prototypes": int(counts.sum()),
            "fit_s": glvq_s,
            "fit_median_s": glvq_median,
            "accuracy": glvq_acc,
            "accuracy_median": statistics.median(glvq_acc),
        },
        "knn1_accuracy_ceiling": float(knn_acc),
        "speedup_vs_glvq": glvq_median / fit_median,
        "accuracy_gap_points": gap_points,
        "meets_targets": {
            "fit_median_s": fit_median <= TARGETS["fit_median_s"],
            "speedup_vs_glvq": glvq_median / fit_median >= TARGETS["speedup_vs_glvq"],
            "accuracy_gap_points": gap_points <= TARGETS["accuracy_gap_points"],
            "predict_one_us": one_median <= TARGETS["predict_one_us"],
        },
    }


def run(repeats: int, seed: int) -> dict[str, Any]:
    """All scenarios; ``accuracy_gap_points`` is GLVQ minus ours (positive: ours is worse)."""
    compile_s = _compile_seconds()
    X, y = synthetic_data(np.random.default_rng(seed), **SCENARIOS["compact"])
    warmup_s, _ = _timed(lambda: [LVQClassifier(random_state=seed, algorithm=a).fit(X, y) for a in ("lvq1", "glvq")])
    return {
        "benchmark": "lvq",
        "seed": seed,
        "repeats": repeats,
        "ours": {
            "n_prototypes": 30,
            "epochs": 100,
            "learning_rate": 0.01,
            "init": "class_samples",
            "default_algorithm": LVQClassifier().algorithm,
            "default_lr_schedule": LVQClassifier().lr_schedule,
            "warmup_fit_s": warmup_s,
            "compile_s": compile_s,
        },
        "glvq_patches": [
            "np.math -> math in phi/phi_prime",
            "minimize x0 flattened to 1-D",
            "deprecated disp option dropped",
        ],
        "targets": TARGETS,
        "scenarios": {name: _scenario(name, repeats, seed) for name in SCENARIOS},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_lvq", description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per method (median reported), default 5")
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic data and the fits, default 0")
    parser.add_argument("--json", action="store_true", help="print compact one-line JSON instead of indented JSON")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    result = run(args.repeats, args.seed)
    json.dump(result, sys.stdout, indent=None if args.json else 2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Contact-state learning for the live-line cell: class codec, feature windows, datasets, LVQ, fuzzy virtual data, metrics.

Pure core (numpy, scikit-learn base classes, numba). The class codec and the feature windows are the
contact-state kernel :mod:`sim.contact_state` (numpy only), shared with the simulation; apart from it
(and :mod:`sim.field_error`), :mod:`learning` imports nothing from ``sim``, ``server`` or ``web``.
"""

from learning.classes import CLASSES, MOTIONS, N_CLASSES, Motion, class_of, motion_of, validate_labels
from learning.dataset import Dataset
from learning.errors import InvalidInputError, LearningError
from learning.features import FEATURE_NAMES, StreamingWindow, select_features, window_bounds, window_features
from learning.fuzzy import (
    RATIO_NAMES,
    FuzzyRuleBase,
    calibrate_scale,
    force_scale,
    generate_virtual,
    plot_membership_functions,
    wrench_ratios,
)
from learning.lvq import LVQClassifier
from learning.metrics import accuracy, confusion_matrix, per_class_recall, plot_confusion
from learning.model_file import load_model, load_model_bytes, save_model

__all__ = [
    "CLASSES",
    "FEATURE_NAMES",
    "MOTIONS",
    "N_CLASSES",
    "Dataset",
    "FuzzyRuleBase",
    "RATIO_NAMES",
    "InvalidInputError",
    "LVQClassifier",
    "LearningError",
    "Motion",
    "StreamingWindow",
    "accuracy",
    "calibrate_scale",
    "class_of",
    "confusion_matrix",
    "force_scale",
    "generate_virtual",
    "load_model",
    "load_model_bytes",
    "motion_of",
    "per_class_recall",
    "plot_confusion",
    "plot_membership_functions",
    "save_model",
    "select_features",
    "validate_labels",
    "window_bounds",
    "window_features",
    "wrench_ratios",
]

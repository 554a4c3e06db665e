"""Contact-state learning for the live-line cell: class codec, feature windows, datasets, LVQ, metrics.

Pure core (numpy, scikit-learn base classes, numba); never imports ``sim``, ``server`` or ``web``.
"""

from learning.classes import CLASSES, MOTIONS, N_CLASSES, Motion, class_of, motion_of, validate_labels
from learning.dataset import Dataset
from learning.errors import InvalidInputError, LearningError
from learning.features import FEATURE_NAMES, StreamingWindow, select_features, window_bounds, window_features
from learning.lvq import LVQClassifier
from learning.metrics import accuracy, confusion_matrix, per_class_recall, plot_confusion
from learning.model_file import load_model, load_model_bytes, save_model

__all__ = [
    "CLASSES",
    "FEATURE_NAMES",
    "MOTIONS",
    "N_CLASSES",
    "Dataset",
    "InvalidInputError",
    "LVQClassifier",
    "LearningError",
    "Motion",
    "StreamingWindow",
    "accuracy",
    "class_of",
    "confusion_matrix",
    "load_model",
    "load_model_bytes",
    "motion_of",
    "per_class_recall",
    "plot_confusion",
    "save_model",
    "select_features",
    "validate_labels",
    "window_bounds",
    "window_features",
]

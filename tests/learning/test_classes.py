"""learning/classes.py: the kernel's codec under learning's names, and label validation."""

import numpy as np
import pytest

from learning import classes
from learning.classes import validate_labels
from learning.errors import InvalidInputError, LearningError
from sim import contact_state


def test_the_codec_is_the_kernels():
    for name in ("CLASSES", "MOTIONS", "N_CLASSES", "Motion", "class_of", "motion_of"):
        assert getattr(classes, name) is getattr(contact_state, name)


def test_learning_errors_carry_field_and_allowed():
    with pytest.raises(LearningError) as info:
        validate_labels(np.array([20]), field="y_train")
    assert isinstance(info.value, InvalidInputError)
    assert info.value.field == "y_train" and info.value.allowed == "integers 1..18"
    assert str(info.value) == "y_train: label 20 is not a class (allowed: integers 1..18)"


def test_validate_labels_returns_int64_and_accepts_whole_floats():
    out = validate_labels(np.array([1.0, 18.0, 7.0]))
    assert out.dtype == np.int64 and out.tolist() == [1, 18, 7]
    assert validate_labels(np.array([], dtype=np.int64)).shape == (0,)


@pytest.mark.parametrize(
    "y, message",
    [
        (np.array([[1, 2]]), "one-dimensional"),
        (np.array([1, 19]), "label 19"),
        (np.array([0, 3]), "label 0"),
        (np.array([1.5]), "whole numbers"),
        (np.array([np.nan]), "whole numbers"),
    ],
)
def test_validate_labels_rejects_with_the_field_name(y, message):
    with pytest.raises(InvalidInputError, match=message) as info:
        validate_labels(y, field="labels")
    assert info.value.field == "labels"

"""The lead's class codec (learning/classes.py): numbering, round trip, table, label validation."""

import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learning import classes
from learning.classes import CLASSES, MOTIONS, N_CLASSES, class_of, motion_of, validate_labels
from learning.errors import InvalidInputError

signs = st.sampled_from((-1, 0, 1))
rolls = st.sampled_from((-1, 1))


@given(dx=signs, dz=signs, dphi=rolls)
def test_class_of_then_motion_of_round_trips(dx, dz, dphi):
    k = class_of(dx, dz, dphi)
    assert 1 <= k <= N_CLASSES
    assert motion_of(k) == (dx, dz, dphi)


@given(k=st.integers(1, N_CLASSES))
def test_motion_of_then_class_of_round_trips(k):
    assert class_of(*motion_of(k)) == k


def test_codec_is_a_bijection_onto_1_to_18():
    codes = {class_of(dx, dz, dphi) for dx in (-1, 0, 1) for dz in (-1, 0, 1) for dphi in (1, -1)}
    assert codes == set(CLASSES) == set(range(1, 19))


def test_paper_class_7_is_hold_x_minus_z_plus_roll():
    # Fig. 8 shows class 7; with the documented numbering it is Dx = 0, Dz = −, Dφ = +.
    assert motion_of(7) == (0, -1, 1)
    assert motion_of(7).describe() == "hold x, push −z, sleeve roll +"


def test_motions_array_matches_motion_of():
    assert MOTIONS.shape == (18, 3) and MOTIONS.dtype == np.int8
    for k in CLASSES:
        assert tuple(MOTIONS[k - 1]) == tuple(motion_of(k))


def test_docstring_table_matches_codec():
    sign = {"−": -1, "0": 0, "+": 1}
    rows = re.findall(r"(\d+)\s+([−0+])\s+([−0+])\s+([−+])", classes.__doc__)
    assert len(rows) == 18
    for k, dx, dz, dphi in rows:
        assert motion_of(int(k)) == (sign[dx], sign[dz], sign[dphi])


@pytest.mark.parametrize("args, field", [((2, 0, 1), "dx"), ((0, -2, 1), "dz"), ((0, 0, 0), "dphi")])
def test_class_of_names_the_bad_sign(args, field):
    with pytest.raises(InvalidInputError) as info:
        class_of(*args)
    assert info.value.field == field


@pytest.mark.parametrize("label", [0, 19, -1, 1.0, True, "3", None])
def test_motion_of_rejects_non_classes(label):
    with pytest.raises(InvalidInputError, match="class"):
        motion_of(label)


def test_motion_of_accepts_numpy_integers():
    assert motion_of(np.int64(18)) == (1, 1, -1)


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

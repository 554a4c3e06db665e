"""Accuracy, 18 × 18 confusion matrix, per-class recall and the confusion plot."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learning.classes import motion_of
from learning.errors import InvalidInputError
from learning.metrics import accuracy, axis_accuracy, confusion_matrix, per_class_recall, plot_confusion

labels = st.lists(st.tuples(st.integers(1, 18), st.integers(1, 18)), min_size=1, max_size=200)


@given(labels)
def test_confusion_matrix_counts_pairs_rows_true(pairs):
    t, p = (np.array(v) for v in zip(*pairs, strict=True))
    m = confusion_matrix(t, p)
    assert m.shape == (18, 18) and m.dtype == np.int64 and m.sum() == len(pairs)
    for a, b in set(pairs):
        assert m[a - 1, b - 1] == pairs.count((a, b))
    assert np.array_equal(m.sum(axis=1), np.bincount(t, minlength=19)[1:])
    assert accuracy(t, p) == pytest.approx(np.trace(m) / m.sum())


@given(labels)
def test_recall_is_diagonal_over_support_and_nan_when_absent(pairs):
    t, p = (np.array(v) for v in zip(*pairs, strict=True))
    r = per_class_recall(t, p)
    assert r.shape == (18,)
    for k in range(1, 19):
        if np.any(t == k):
            assert r[k - 1] == pytest.approx(np.mean(p[t == k] == k))
        else:
            assert np.isnan(r[k - 1])


def test_known_example():
    t = np.array([1, 1, 2, 18])
    p = np.array([1, 2, 2, 1])
    assert accuracy(t, p) == 0.5
    m = confusion_matrix(t, p)
    assert m[0, 0] == 1 and m[0, 1] == 1 and m[1, 1] == 1 and m[17, 0] == 1
    r = per_class_recall(t, p)
    assert r[0] == 0.5 and r[1] == 1.0 and r[17] == 0.0 and np.isnan(r[5])


@pytest.mark.parametrize(
    "t, p, field",
    [
        ([1, 2], [1], "y_pred"),
        ([0, 2], [1, 2], "y_true"),
        ([1, 2], [1, 19], "y_pred"),
        ([], [], "y_true"),
    ],
)
def test_bad_labels_name_the_field(t, p, field):
    with pytest.raises(InvalidInputError) as info:
        accuracy(np.array(t, dtype=np.int64), np.array(p, dtype=np.int64))
    assert info.value.field == field


def test_plot_confusion_writes_a_png(tmp_path):
    m = confusion_matrix(np.repeat(np.arange(1, 19), 3), np.repeat(np.arange(1, 19), 3))
    out = plot_confusion(m, tmp_path / "sub" / "confusion.png", title="LVQ on type A")
    assert out == tmp_path / "sub" / "confusion.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in out.parent.iterdir()] == ["confusion.png"]
    with pytest.raises(InvalidInputError) as info:
        plot_confusion(np.zeros((3, 3)), tmp_path / "x.png", title="bad")
    assert info.value.field == "matrix"


@given(st.lists(st.tuples(st.integers(1, 18), st.integers(1, 18)), min_size=1, max_size=60))
def test_axis_accuracy_counts_matching_motion_signs(pairs):
    t, p = (np.array(v) for v in zip(*pairs, strict=True))
    got = axis_accuracy(t, p)
    assert set(got) == {"x", "z", "roll"}
    for name, col in (("x", 0), ("z", 1), ("roll", 2)):
        expected = np.mean([motion_of(int(a))[col] == motion_of(int(b))[col] for a, b in zip(t, p, strict=True)])
        assert got[name] == pytest.approx(expected)
        assert got[name] >= accuracy(t, p)  # a right class is right on every axis


def test_axis_accuracy_examples_and_errors():
    # 7 = (0, −, +) vs 8 = (0, −, −): only the roll sign differs; 1 = (−, −, +) vs 18 = (+, +, −): all differ.
    assert axis_accuracy([7, 1], [8, 18]) == {"x": 0.5, "z": 0.5, "roll": 0.0}
    with pytest.raises(InvalidInputError) as info:
        axis_accuracy([], [])
    assert info.value.field == "y_true"

"""The contact-state kernel (sim/contact_state.py): class codec, features, window tiling, online windows."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sim import contact_state
from sim.contact_state import (
    CLASSES,
    FEATURE_COLUMNS,
    FEATURE_NAMES,
    MOTIONS,
    N_CLASSES,
    SlidingWindow,
    StreamingWindow,
    class_of,
    instruction,
    motion_of,
    select_features,
    steps_for_windows,
    window_bounds,
    window_features,
    window_means,
)
from sim.errors import InvalidParameterError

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
    rows = re.findall(r"(\d+)\s+([−0+])\s+([−0+])\s+([−+])", contact_state.__doc__)
    assert len(rows) == 18
    for k, dx, dz, dphi in rows:
        assert motion_of(int(k)) == (sign[dx], sign[dz], sign[dphi])


@pytest.mark.parametrize("args, field", [((2, 0, 1), "dx"), ((0, -2, 1), "dz"), ((0, 0, 0), "dphi")])
def test_class_of_names_the_bad_sign(args, field):
    with pytest.raises(InvalidParameterError) as info:
        class_of(*args)
    assert info.value.field == field


@pytest.mark.parametrize("label", [0, 19, -1, 1.0, True, "3", None])
def test_motion_of_rejects_non_classes(label):
    with pytest.raises(InvalidParameterError, match="class"):
        motion_of(label)


def test_motion_of_accepts_numpy_integers():
    assert motion_of(np.int64(18)) == (1, 1, -1)


finite = st.floats(-1e3, 1e3, allow_nan=False)


def test_twenty_seconds_at_1khz_give_300_windows_at_15hz():
    bounds = window_bounds(20_000)
    assert bounds.shape == (300, 2)
    k = np.arange(301)
    edges = (k * 1000) // 15  # exact integer floor(k·1000/15)
    assert np.array_equal(bounds[:, 0], edges[:-1]) and np.array_equal(bounds[:, 1], edges[1:])
    assert bounds[-1, 1] == 20_000
    assert set(np.diff(bounds, axis=1).ravel()) == {66, 67}


def test_eighteen_cases_give_the_papers_5400_samples():
    assert 18 * window_features(np.zeros((20_000, 6))).shape[0] == 5400


@given(
    n=st.integers(0, 5000),
    stream=st.sampled_from([1000.0, 500.0, 1024.0]),
    sample=st.sampled_from([15.0, 10.0, 7.0, 33.3]),
)
def test_windows_tile_the_stream_without_gaps(n, stream, sample):
    b = window_bounds(n, stream_rate_hz=stream, sample_rate_hz=sample)
    if b.size:
        assert b[0, 0] == 0 and np.all(b[1:, 0] == b[:-1, 1]) and np.all(b[:, 1] > b[:, 0])
        assert b[-1, 1] <= n
    # The next window would overrun the stream: every complete window is counted.
    assert np.floor((b.shape[0] + 1) * stream / sample + 1e-9) > n


def test_trailing_partial_window_is_dropped():
    # Boundaries 0, 66, 133, 200, ...: the first window is 66 steps, the second 67.
    assert window_bounds(65).shape == (0, 2)
    assert window_bounds(132).tolist() == [[0, 66]]
    assert window_bounds(133).tolist() == [[0, 66], [66, 133]]


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 400), st.just(6)), elements=finite))
def test_window_features_are_the_means_of_the_selected_columns(wrench):
    out = window_features(wrench)
    bounds = window_bounds(wrench.shape[0])
    assert out.shape == (bounds.shape[0], 5)
    for row, (a, b) in zip(out, bounds, strict=True):
        np.testing.assert_allclose(row, wrench[a:b][:, list(FEATURE_COLUMNS)].mean(axis=0), rtol=1e-12, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(60, 300), st.just(6)), elements=finite), st.floats(-100, 100))
def test_window_means_are_affine_equivariant(wrench, shift):
    # Means commute with affine maps: what the LVQ sees scales with the force.
    np.testing.assert_allclose(window_features(2.0 * wrench + shift), 2.0 * window_features(wrench) + shift, atol=1e-8)


def test_constant_stream_gives_its_constant():
    wrench = np.tile(np.array([1.0, -2.0, 3.0, 0.1, 99.0, -0.2]), (1000, 1))
    out = window_features(wrench)
    np.testing.assert_allclose(out, np.tile([1.0, -2.0, 3.0, 0.1, -0.2], (out.shape[0], 1)))


def test_my_is_dropped():
    assert FEATURE_NAMES == ("Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "Mz_Nm")
    w = np.arange(12.0).reshape(2, 6)
    assert np.array_equal(select_features(w), w[:, [0, 1, 2, 3, 5]])
    assert select_features(np.arange(6.0)).shape == (5,)


@settings(max_examples=20, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 500), st.just(6)), elements=finite))
def test_streaming_window_reproduces_window_features(wrench):
    stream = StreamingWindow()
    emitted = [m for m in (stream.push(w) for w in wrench) if m is not None]
    expected = window_features(wrench)
    assert len(emitted) == expected.shape[0] == stream.samples_emitted
    if emitted:
        np.testing.assert_allclose(np.array(emitted), expected, rtol=1e-12, atol=1e-9)
    assert stream.steps_pushed == wrench.shape[0]


def test_streaming_window_emits_on_the_closing_step_and_resets():
    stream = StreamingWindow()
    closes = [i for i in range(20_000) if stream.push(np.ones(6)) is not None]
    assert closes == [int(b) - 1 for b in window_bounds(20_000)[:, 1]]
    stream.reset()
    assert stream.steps_pushed == 0 and stream.samples_emitted == 0
    assert all(stream.push(np.ones(6)) is None for _ in range(65))
    np.testing.assert_allclose(stream.push(np.ones(6)), np.ones(5))


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: window_features(np.zeros((10, 5))), "wrench"),
        (lambda: window_features(np.full((100, 6), np.nan)), "wrench"),
        (lambda: window_bounds(-1), "n_steps"),
        (lambda: window_bounds(10, sample_rate_hz=0.0), "sample_rate_hz"),
        (lambda: window_bounds(10, stream_rate_hz=float("inf")), "stream_rate_hz"),
        (lambda: window_bounds(10, sample_rate_hz=2000.0), "sample_rate_hz"),
        (lambda: StreamingWindow().push(np.zeros(5)), "wrench"),
        (lambda: StreamingWindow().push(np.array([np.inf, 0, 0, 0, 0, 0])), "wrench"),
        (lambda: select_features(np.zeros((3, 4))), "wrench"),
        (lambda: motion_of(19), "label"),
    ],
)
def test_bad_input_names_the_field(call, field):
    with pytest.raises(InvalidParameterError) as info:
        call()
    assert info.value.field == field


def test_instruction_is_the_motion_description():
    assert instruction(7) == motion_of(7).describe() == "hold x, push −z, sleeve roll +"


@given(n=st.integers(0, 400), sample=st.sampled_from([15.0, 10.0, 7.0, 33.3]))
def test_steps_for_windows_is_the_window_boundary(n, sample):
    bounds = window_bounds(steps_for_windows(n, sample_rate_hz=sample), sample_rate_hz=sample)
    assert bounds.shape[0] == n
    if n:
        assert bounds[-1, 1] == steps_for_windows(n, sample_rate_hz=sample)


@settings(max_examples=30, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 600), st.integers(1, 3)), elements=finite))
def test_window_means_are_the_means_of_each_window(stream):
    bounds = window_bounds(stream.shape[0])
    out = window_means(stream, bounds)
    assert out.shape == (bounds.shape[0], stream.shape[1])
    for row, (a, b) in zip(out, bounds, strict=True):
        np.testing.assert_allclose(row, stream[a:b].mean(axis=0), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(window_means(stream[:, 0], bounds), out[:, 0], rtol=1e-15)


@settings(max_examples=30, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 300), st.just(5)), elements=finite), st.integers(1, 80))
def test_sliding_window_is_the_mean_of_the_last_rows(rows, size):
    window = SlidingWindow(size)
    for i, row in enumerate(rows):
        window.push(row)
        assert window.full == (i + 1 >= size)
    np.testing.assert_allclose(window.mean(), rows[-size:].mean(axis=0), rtol=1e-12, atol=1e-9)


def test_sliding_window_rejects_a_bad_size():
    with pytest.raises(InvalidParameterError) as info:
        SlidingWindow(0)
    assert info.value.field == "size" and info.value.allowed

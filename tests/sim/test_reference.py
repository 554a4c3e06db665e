"""Reference trajectory (Fig. 10) and the limits on the discrete-event modification x_d and roll."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.reference import ReferenceTrajectory


def _ref():
    ref = ReferenceTrajectory(0.001, 0.01, 0.008, 0.02, math.radians(10), math.radians(10))
    ref.reset(np.array([0.001, 0.2, 0.0]), 0.05)
    return ref


def test_advances_at_insertion_speed_and_holds():
    ref = _ref()
    for _ in range(1000):
        ref.step((0.0, 0.0, 0.0), 0.05, True)
    assert np.allclose(ref.position, [0.001, 0.19, 0.0])
    for _ in range(500):
        ref.step((0.0, 0.0, 0.0), 0.05, False)
    assert np.allclose(ref.position, [0.001, 0.19, 0.0])


@settings(max_examples=100, deadline=None)
@given(
    st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-0.05, 0.05)),
    st.floats(-1.0, 1.0),
    st.integers(1, 2000),
)
def test_offset_and_roll_are_limited_and_slewed(offset, roll, steps):
    ref = _ref()
    prev = ref.offset.copy()
    prev_roll = ref.roll_rad
    for _ in range(steps):
        ref.step(offset, roll, False)
        assert np.all(np.abs(ref.offset - prev) <= 0.02 * 0.001 + 1e-15)
        assert abs(ref.roll_rad - prev_roll) <= math.radians(10) * 0.001 + 1e-15
        prev, prev_roll = ref.offset.copy(), ref.roll_rad
    assert np.all(np.abs(ref.offset) <= 0.008 + 1e-15)
    assert abs(ref.roll_rad) <= math.radians(10) + 1e-15
    goal = np.clip(offset, -0.008, 0.008)
    if steps * 0.02 * 0.001 >= 0.016:
        assert np.allclose(ref.offset, goal)
    assert np.allclose(ref.position, np.array([0.001, 0.2, 0.0]) + ref.offset)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01), st.floats(-0.01, 0.01)),
            st.booleans(),
            st.integers(1, 300),
        ),
        min_size=1,
        max_size=6,
    )
)
def test_position_is_start_plus_offset_minus_travel_after_every_step(segments):
    ref = _ref()
    ref.position[:] = 99.0  # someone else wrote the array since the reset: the first step must rewrite it all
    for offset, advance, steps in segments:
        for _ in range(steps):
            ref.step(offset, 0.0, advance)
            (sx, sy, sz), (ox, oy, oz) = ref.start.tolist(), ref.offset.tolist()
            assert ref.position.tolist() == [sx + ox, (sy + oy) - ref.travel_m, sz + oz]

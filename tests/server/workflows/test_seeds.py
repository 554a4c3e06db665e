"""Start poses (server/workflows/seeds.py): seed 0 exact, jittered poses within the spread and the limits,
reproducible per (key, condition index, seed) and shared by every row of an experiment."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from server.workflows.seeds import jitter_condition, start_pose, start_poses
from sim.conditions import CONDITION_LIMITS, InitialCondition

conditions = st.builds(
    InitialCondition,
    x_offset_mm=st.floats(-6, 6),
    z_offset_mm=st.floats(-6, 6),
    sleeve_roll_deg=st.floats(-10, 10),
)
spreads = st.floats(0, 5)


@given(conditions, st.integers(0, 10**6), st.integers(0, 50), st.integers(1, 10**6), spreads, spreads)
def test_a_jittered_pose_stays_within_its_spread_and_the_limits(condition, key, ci, seed, offset_mm, roll_deg):
    moved = start_pose(condition, key=key, condition_index=ci, seed=seed, offset_mm=offset_mm, roll_deg=roll_deg)
    for name, spread in (("x_offset_mm", offset_mm), ("z_offset_mm", offset_mm), ("sleeve_roll_deg", roll_deg)):
        before, after = getattr(condition, name), getattr(moved, name)
        assert abs(after) <= CONDITION_LIMITS[name]
        assert abs(after - before) <= spread + 1e-12


@given(conditions, st.integers(0, 10**6), st.integers(0, 50), spreads, spreads)
def test_seed_zero_and_zero_spread_start_at_the_condition(condition, key, ci, offset_mm, roll_deg):
    assert (
        start_pose(condition, key=key, condition_index=ci, seed=0, offset_mm=offset_mm, roll_deg=roll_deg) is condition
    )
    assert start_pose(condition, key=key, condition_index=ci, seed=3, offset_mm=0.0, roll_deg=0.0) is condition


@given(conditions, st.integers(0, 10**6), st.integers(0, 50), st.integers(1, 10**6))
def test_a_pose_is_the_draw_of_its_own_rng_key(condition, key, ci, seed):
    expected = jitter_condition(condition, np.random.default_rng([key, ci, seed]), offset_mm=0.5, roll_deg=0.5)
    assert start_pose(condition, key=key, condition_index=ci, seed=seed, offset_mm=0.5, roll_deg=0.5) == expected


def test_start_poses_index_by_condition_then_seed_and_differ_between_keys():
    grid = [InitialCondition(1.0, 0.0, 0.0), InitialCondition(0.0, 0.0, 2.0)]
    poses = start_poses(grid, range(4), key=7, offset_mm=0.5, roll_deg=0.5)
    assert [len(row) for row in poses] == [4, 4]
    assert poses[1][2] == start_pose(grid[1], key=7, condition_index=1, seed=2, offset_mm=0.5, roll_deg=0.5)
    other = start_poses(grid, range(4), key=8, offset_mm=0.5, roll_deg=0.5)
    assert poses[0][1] != other[0][1] and poses[0][0] == other[0][0] == grid[0]

"""The success-table cell (server/workflows/success.py): counts, rate, mean time of the successes only."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from server.workflows.success import summarize

results = st.lists(
    st.fixed_dictionaries(
        {
            "success": st.booleans(),
            "event": st.sampled_from(["inserted", "jammed", "escaped", "timeout"]),
            "insertion_time_s": st.floats(0, 100),
            "max_force_N": st.floats(0, 500),
        }
    ),
    max_size=30,
)


@given(results)
def test_counts_rate_and_events_add_up(runs):
    cell = summarize(runs)
    assert cell.n == len(runs) and 0 <= cell.successes <= cell.n
    assert cell.success_rate == (cell.successes / cell.n if runs else 0.0)
    assert sum(cell.events.values()) == cell.n and cell.outcomes == [r["event"] for r in runs]
    assert cell.max_force_N == (max(r["max_force_N"] for r in runs) if runs else 0.0)


@given(results)
def test_the_mean_time_is_over_the_successes_only(runs):
    cell = summarize(runs)
    times = [r["insertion_time_s"] for r in runs if r["success"]]
    if not times:
        assert cell.mean_insertion_time_s is None
    else:
        assert min(times) - 1e-9 <= cell.mean_insertion_time_s <= max(times) + 1e-9
        assert math.isclose(cell.mean_insertion_time_s, math.fsum(times) / len(times), rel_tol=1e-12, abs_tol=1e-12)

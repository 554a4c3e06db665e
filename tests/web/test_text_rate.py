"""The live-text rate limit: at most one update per interval, no repeats, and the newest text wins."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from web.errors import StudioInputError
from web.text_rate import RateLimitedText

OFFERS = st.lists(st.tuples(st.floats(0.0, 0.5), st.sampled_from(["a", "b", "c"])), min_size=1, max_size=60)


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


@given(OFFERS, st.floats(1.0, 60.0))
def test_updates_are_an_interval_apart_never_repeat_and_an_on_time_new_text_goes_out(offers, rate_hz):
    clock, shown = FakeClock(), []
    text = RateLimitedText(shown.append, rate_hz=rate_hz, clock=clock)
    sent_at: list[float] = []
    for gap_s, value in offers:
        clock.now_s += gap_s
        due = not sent_at or clock.now_s - sent_at[-1] >= 1.0 / rate_hz
        new = not shown or shown[-1] != value
        assert text.offer(value) == (due and new)
        if due and new:
            sent_at.append(clock.now_s)
    assert all(b - a >= 1.0 / rate_hz - 1e-12 for a, b in zip(sent_at, sent_at[1:], strict=False))
    assert all(a != b for a, b in zip(shown, shown[1:], strict=False)), "the text already shown is never resent"


def test_without_a_rate_every_new_text_goes_out_and_show_now_overrides_the_interval():
    clock, shown = FakeClock(), []
    every = RateLimitedText(shown.append, rate_hz=None, clock=clock)
    assert [every.offer(t) for t in ("a", "a", "b", "c")] == [True, False, True, True]
    limited = RateLimitedText(shown.append, rate_hz=5.0, clock=clock)
    assert limited.offer("x") and not limited.offer("y"), "0.2 s have not passed"
    limited.show_now("done")
    assert shown[-1] == "done"
    clock.now_s += 0.1
    assert not limited.offer("z"), "show_now starts a new interval"


@pytest.mark.parametrize("rate_hz", [0.0, -1.0, math.nan, math.inf])
def test_a_bad_rate_names_the_field(rate_hz):
    with pytest.raises(StudioInputError) as info:
        RateLimitedText(lambda _t: None, rate_hz=rate_hz)
    assert info.value.field == "rate_hz" and "> 0" in info.value.allowed

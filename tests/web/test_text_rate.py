"""The live-text rate limit: at most one update per clock slot, no repeats, texts of a frame together."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from web.errors import StudioInputError
from web.text_rate import RateLimitedText, TextSlots

OFFERS = st.lists(st.tuples(st.floats(0.0, 0.5), st.sampled_from(["a", "b", "c"])), min_size=1, max_size=60)


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


@given(OFFERS, st.floats(1.0, 60.0))
def test_one_update_per_slot_never_a_repeat_and_a_new_text_in_a_fresh_slot_goes_out(offers, rate_hz):
    clock, shown = FakeClock(), []
    text = RateLimitedText(shown.append, rate_hz=rate_hz, clock=clock)
    slots: list[int] = []
    for gap_s, value in offers:
        clock.now_s += gap_s
        slot = math.floor(clock.now_s * rate_hz)
        fresh = not slots or slot > slots[-1]
        new = not shown or shown[-1] != value
        assert text.offer(value) == (fresh and new)
        if fresh and new:
            slots.append(slot)
    assert len(slots) == len(set(slots)), "at most one update per slot"
    assert all(a != b for a, b in zip(shown, shown[1:], strict=False)), "the text already shown is never resent"


@given(
    st.lists(st.tuples(st.floats(0.0, 0.3), st.booleans(), st.booleans()), min_size=1, max_size=80),
    st.floats(1.0, 30.0),
    st.floats(0.0, 5.0),
)
def test_texts_of_the_same_frames_show_the_same_frame(frames, rate_hz, start_s):
    """The overlay and the panel, on one frame's slots: whatever each sent before (one may repeat where the
    other changes), after every frame whose both texts are new they show that frame or are both held."""
    clock = FakeClock()
    clock.now_s = start_s
    slots = TextSlots(rate_hz, clock=clock)
    overlay_shown: list[str] = []
    panel_shown: list[str] = []
    overlay = RateLimitedText(overlay_shown.append, rate_hz=rate_hz, clock=clock, slots=slots)
    panel = RateLimitedText(panel_shown.append, rate_hz=rate_hz, clock=clock, slots=slots)
    sent_slots: list[int] = []
    for i, (gap_s, overlay_changes, panel_changes) in enumerate(frames):
        clock.now_s += gap_s
        frame = object()
        sent = (
            overlay.offer(f"o{i}" if overlay_changes else "o", frame=frame),
            panel.offer(f"p{i}" if panel_changes else "p", frame=frame),
        )
        if overlay_changes and panel_changes and i > 0:
            assert sent[0] == sent[1], f"frame {i}: one text changed without the other"
        if any(sent):
            sent_slots.append(math.floor(clock.now_s * rate_hz))
    assert len(sent_slots) == len(set(sent_slots)), "the frames that send are a slot apart"


def test_without_a_rate_every_new_text_goes_out_and_show_now_overrides_the_interval():
    clock, shown = FakeClock(), []
    every = RateLimitedText(shown.append, rate_hz=None, clock=clock)
    assert [every.offer(t) for t in ("a", "a", "b", "c")] == [True, False, True, True]
    limited = RateLimitedText(shown.append, rate_hz=5.0, clock=clock)
    clock.now_s = 0.01
    assert limited.offer("x") and not limited.offer("y"), "the slot [0, 0.2) s has sent"
    clock.now_s = 0.25
    limited.show_now("done")
    assert shown[-1] == "done"
    clock.now_s = 0.35
    assert not limited.offer("z"), "show_now used the slot [0.2, 0.4) s"
    clock.now_s = 0.4
    assert limited.offer("z"), "a new slot"


@pytest.mark.parametrize("rate_hz", [0.0, -1.0, math.nan, math.inf])
def test_a_bad_rate_names_the_field(rate_hz):
    with pytest.raises(StudioInputError) as info:
        RateLimitedText(lambda _t: None, rate_hz=rate_hz)
    assert info.value.field == "rate_hz" and "> 0" in info.value.allowed


def test_show_now_of_one_text_does_not_split_a_frame_shared_with_another():
    """A panel's immediate text (a run ending) between the overlay's and the panel's offer of one frame must
    not change that frame's answer: the two would show different frames (the run clock would disagree)."""
    clock = FakeClock()
    slots = TextSlots(5.0, clock=clock)
    overlay_shown: list[str] = []
    panel_shown: list[str] = []
    overlay = RateLimitedText(overlay_shown.append, rate_hz=5.0, clock=clock, slots=slots)
    panel = RateLimitedText(panel_shown.append, rate_hz=5.0, clock=clock, slots=slots)
    frame = object()
    assert overlay.offer("overlay t=0.09", frame=frame)
    panel.show_now("run finished")
    assert panel.offer("panel t=0.09", frame=frame), "the frame's slot opened for the overlay, so for the panel"
    assert (overlay_shown[-1], panel_shown[-1]) == ("overlay t=0.09", "panel t=0.09")

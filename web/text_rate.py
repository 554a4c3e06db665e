"""Text that changes every frame (the overlay labels, the live status panels), sent at a reading rate.

Every text update re-lays out markdown or a label in every browser, on the page's main thread, where
the operator's keys and mouse wait their turn: at the scene's 30 Hz the studio's live texts kept that
thread busy and the input queued behind them. A person reads a few updates per second, so
:class:`RateLimitedText` passes a new text on at most once per slot of the wall clock, a slot being
``1 / TEXT_RATE_HZ`` seconds (slot ``k`` is ``[k, k + 1) / rate``), and never sends the text already shown.
Texts that show the same published frame (the overlay labels and the run panel) share
:data:`FRAME_TEXT_SLOTS`, which decides once per frame whether that frame opens a slot, so they change on
the same frames whatever each of them sent before: one clock.
A text that arrives in a slot already used is dropped, not deferred: the display thread offers the newest
text with every frame (32 Hz while a task runs, 10 Hz on a finished episode), so the shown text is at most
one slot and a frame old, and a stale deferred text can never overwrite a newer one.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from web.errors import StudioInputError

#: Updates per wall second of a live text, Hz.
TEXT_RATE_HZ = 5.0


class TextSlots:
    """The wall-clock slots (``1 / rate_hz`` s) shared by the texts of one published frame.

    :meth:`opens` answers once per frame object and gives every later caller with the same frame the same
    answer, so the texts of a frame are all sent or all held.

    Raises:
        StudioInputError: ``rate_hz`` is not finite > 0 (field ``rate_hz``).
    """

    def __init__(self, rate_hz: float = TEXT_RATE_HZ, *, clock: Callable[[], float] = time.monotonic) -> None:
        _check_rate(rate_hz)
        self._rate_hz, self._clock = float(rate_hz), clock
        self._slot = -math.inf
        self._frame: object = None
        self._opens = False
        self._lock = threading.Lock()

    def opens(self, frame: object) -> bool:
        """Whether ``frame`` is the first frame offered in its slot (the same answer for every call with it)."""
        with self._lock:
            if frame is not self._frame:
                slot = math.floor(self._clock() * self._rate_hz)
                self._frame, self._opens = frame, slot > self._slot
                if self._opens:
                    self._slot = slot
            return self._opens


def _check_rate(rate_hz: float | None) -> None:
    if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise StudioInputError(
            "rate_hz", f"rate_hz: {rate_hz!r} is not a rate (allowed: finite > 0 Hz)", allowed="finite > 0 Hz"
        )


#: The slots of the texts that show the cell's published frames (overlay labels, run panel).
FRAME_TEXT_SLOTS = TextSlots()


class RateLimitedText:
    """Sets ``setter(text)`` at most once per wall-clock slot of ``1 / rate_hz`` s (module docstring),
    skipping repeats.

    Args:
        setter: what shows the text (e.g. ``lambda t: setattr(handle, "content", t)``).
        rate_hz: slots per second of the text's own slots, finite > 0; None: every new text (only repeats
            are skipped, ``slots`` unused).
        clock: monotonic seconds of the own slots (tests pass their own).
        slots: slots shared with the other texts of the same frames (e.g. :data:`FRAME_TEXT_SLOTS`) instead
            of slots of its own: an offer with a ``frame`` is sent in that frame's slot, decided once for
            every text of it.

    Raises:
        StudioInputError: ``rate_hz`` is not finite > 0 (field ``rate_hz``).
    """

    def __init__(
        self,
        setter: Callable[[str], None],
        *,
        rate_hz: float | None = TEXT_RATE_HZ,
        clock: Callable[[], float] = time.monotonic,
        slots: TextSlots | None = None,
    ) -> None:
        _check_rate(rate_hz)
        self._setter = setter
        self._own_slots = None if rate_hz is None else TextSlots(rate_hz, clock=clock)
        self._shared_slots = slots
        self._shown: str | None = None
        self._lock = threading.Lock()

    def offer(self, text: str, *, frame: object = None) -> bool:
        """Show ``text`` if it differs from the shown one and its slot has sent nothing yet; True if sent.

        ``frame``: the published frame the text shows; with shared ``slots`` the texts of one frame are
        sent or held together. None: this offer alone, in the text's own slots.
        """
        with self._lock:
            if text == self._shown:
                return False
            if self._own_slots is not None:
                if frame is not None and self._shared_slots is not None:
                    opens = self._shared_slots.opens(frame)
                else:
                    opens = self._own_slots.opens(object())  # a key of its own: one answer per offer
                if not opens:
                    return False
            self._shown = text
        self._setter(text)
        return True

    def show_now(self, text: str) -> None:
        """Show ``text`` at once (a state change the operator must see, e.g. a take ending); it uses the slot."""
        with self._lock:
            self._shown = text
            if self._own_slots is not None:  # never the shared slots: their answer for a frame must hold
                self._own_slots.opens(object())
        self._setter(text)

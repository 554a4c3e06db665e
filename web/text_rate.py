"""Text that changes every frame (the overlay labels, the live status panels), sent at a reading rate.

Every text update re-lays out markdown or a label in every browser, on the page's main thread, where
the operator's keys and mouse wait their turn: at the scene's 30 Hz the studio's live texts kept that
thread busy and the input queued behind them. A person reads a few updates per second, so
:class:`RateLimitedText` passes a new text on at most once per slot of the wall clock, a slot being
``1 / TEXT_RATE_HZ`` seconds (slot ``k`` is ``[k, k + 1) / rate``), and never sends the text already shown.
The slots are the same for every text, so texts offered with the same frame (the overlay labels and the
run panel) change together, on the first frame of a slot: one clock, whatever each text sent before.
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


class RateLimitedText:
    """Sets ``setter(text)`` at most once per wall-clock slot of ``1 / rate_hz`` s (module docstring),
    skipping repeats.

    Args:
        setter: what shows the text (e.g. ``lambda t: setattr(handle, "content", t)``).
        rate_hz: slots per second, finite > 0; None: every new text (only repeats are skipped).
        clock: monotonic seconds (tests pass their own).

    Raises:
        StudioInputError: ``rate_hz`` is not finite > 0 (field ``rate_hz``).
    """

    def __init__(
        self,
        setter: Callable[[str], None],
        *,
        rate_hz: float | None = TEXT_RATE_HZ,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise StudioInputError(
                "rate_hz", f"rate_hz: {rate_hz!r} is not a rate (allowed: finite > 0 Hz)", allowed="finite > 0 Hz"
            )
        self._setter = setter
        self._rate_hz = rate_hz
        self._clock = clock
        self._shown: str | None = None
        self._sent_slot: float = -math.inf
        self._lock = threading.Lock()

    def _slot(self) -> float:
        now = self._clock()
        return now if self._rate_hz is None else float(math.floor(now * self._rate_hz))

    def offer(self, text: str) -> bool:
        """Show ``text`` if it differs from the shown one and this slot has sent nothing yet; True if sent."""
        with self._lock:
            slot = self._slot()
            if text == self._shown or (self._rate_hz is not None and slot <= self._sent_slot):
                return False
            self._shown, self._sent_slot = text, slot
        self._setter(text)
        return True

    def show_now(self, text: str) -> None:
        """Show ``text`` at once (a state change the operator must see, e.g. a take ending); it uses the slot."""
        with self._lock:
            self._shown, self._sent_slot = text, self._slot()
        self._setter(text)

"""Text that changes every frame (the overlay labels, the live status panels), sent at a reading rate.

Every text update re-lays out markdown or a label in every browser, on the page's main thread, where
the operator's keys and mouse wait their turn: at the scene's 30 Hz the studio's live texts kept that
thread busy and the input queued behind them. A person reads a few updates per second, so
:class:`RateLimitedText` passes a new text on at most :data:`TEXT_RATE_HZ` times per wall second and
never sends the text already shown. A text that arrives too early is dropped, not deferred: the display
thread offers the newest text with every frame (32 Hz while a task runs, 10 Hz on a finished episode),
so the shown text is at most one interval old, and a stale deferred text can never overwrite a newer one.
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
    """Sets ``setter(text)`` at most ``rate_hz`` times per second of ``clock`` (s), skipping repeats.

    Args:
        setter: what shows the text (e.g. ``lambda t: setattr(handle, "content", t)``).
        rate_hz: most updates per second, finite > 0; None: every new text (only repeats are skipped).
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
        self._interval_s = 0.0 if rate_hz is None else 1.0 / float(rate_hz)
        self._clock = clock
        self._shown: str | None = None
        self._sent_at = -math.inf
        self._lock = threading.Lock()

    def offer(self, text: str) -> bool:
        """Show ``text`` if it differs from the shown one and the last update is an interval old; True if sent."""
        with self._lock:
            now = self._clock()
            if text == self._shown or now - self._sent_at < self._interval_s:
                return False
            self._shown, self._sent_at = text, now
        self._setter(text)
        return True

    def show_now(self, text: str) -> None:
        """Show ``text`` at once (a state change the operator must see, e.g. a take ending)."""
        with self._lock:
            self._shown, self._sent_at = text, self._clock()
        self._setter(text)

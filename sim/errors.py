"""The one exception root of :mod:`sim`.

Every error raised on purpose by the simulation derives from :class:`SimError`, so callers (the service
layer, the CLI) can catch the package's failures without catching programming errors.
"""

from __future__ import annotations


class SimError(Exception):
    """Root of every error raised on purpose by :mod:`sim`."""


class InvalidParameterError(SimError, ValueError):
    """A parameter is missing, of the wrong type or out of its allowed range.

    ``field`` names the offending parameter (the JSON key the user wrote) and ``allowed`` describes the
    allowed range, so that an API can report both without parsing the message.
    """

    def __init__(self, field: str, message: str, *, allowed: str | None = None) -> None:
        self.field = field
        self.allowed = allowed
        text = f"{field}: {message}"
        if allowed:
            text += f" (allowed: {allowed})"
        super().__init__(text)

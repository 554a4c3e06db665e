"""The one exception root of :mod:`server`.

Every error the service layer raises on purpose derives from :class:`ServerError`. The API maps the
subclasses to HTTP status codes (404, 409, 422) and the CLI prints them as one line; ``field`` and
``allowed`` travel with the error so a client sees which input was wrong and what would be accepted.
"""

from __future__ import annotations


class ServerError(Exception):
    """Root of every error raised on purpose by :mod:`server`."""

    def __init__(self, message: str, *, field: str | None = None, allowed: str | None = None) -> None:
        self.field = field
        self.allowed = allowed
        self.message = message
        text = f"{field}: {message}" if field else message
        if allowed:
            text += f" (allowed: {allowed})"
        super().__init__(text)


class NotFound(ServerError):
    """The referenced entity does not exist (HTTP 404)."""


class Conflict(ServerError):
    """The request contradicts the stored state: a duplicate name, an immutable or busy entity (HTTP 409)."""


class Invalid(ServerError, ValueError):
    """A parameter is malformed or out of its allowed range (HTTP 422)."""

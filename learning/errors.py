"""The one exception root of :mod:`learning`."""

from __future__ import annotations


class LearningError(Exception):
    """Root of every error raised on purpose by :mod:`learning`."""


class InvalidInputError(LearningError, ValueError):
    """An argument or file content is malformed or out of range.

    ``field`` names the offending parameter or file entry; ``allowed`` says what would be accepted.
    """

    def __init__(self, field: str, message: str, *, allowed: str | None = None) -> None:
        self.field = field
        self.allowed = allowed
        text = f"{field}: {message}"
        if allowed:
            text += f" (allowed: {allowed})"
        super().__init__(text)

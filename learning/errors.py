"""The one exception root of :mod:`learning`."""

from __future__ import annotations

from sim.field_error import FieldError


class LearningError(Exception):
    """Root of every error raised on purpose by :mod:`learning`."""


class InvalidInputError(LearningError, FieldError):
    """An argument or file content is malformed or out of range.

    ``field`` names the offending parameter or file entry; ``allowed`` says what would be accepted.
    """

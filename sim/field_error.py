"""The ``field`` / ``allowed`` shape shared by the parameter errors of :mod:`sim` and :mod:`learning`.

Each package keeps its own exception root (:class:`sim.errors.SimError`, ``learning.errors.LearningError``);
their parameter errors mix this class in so that the message format and the two attributes are defined once.
"""

from __future__ import annotations


class FieldError(ValueError):
    """A value is malformed or out of range.

    Attributes:
        field: the offending parameter (the JSON key or argument name the user wrote).
        allowed: what would be accepted (a range, a list of names), or ``None``.

    ``str(error)`` is ``"field: message (allowed: ...)"``.
    """

    def __init__(self, field: str, message: str, *, allowed: str | None = None) -> None:
        self.field = field
        self.allowed = allowed
        text = f"{field}: {message}"
        if allowed:
            text += f" (allowed: {allowed})"
        super().__init__(text)

"""The studio's exception root: an operator input outside its allowed range."""

from __future__ import annotations


class StudioInputError(ValueError):
    """An input typed or dragged in the studio that is outside its range; ``field`` names it and
    ``allowed`` gives the range (the notification shows the message)."""

    def __init__(self, field: str, message: str, *, allowed: str) -> None:
        super().__init__(message)
        self.field = field
        self.allowed = allowed

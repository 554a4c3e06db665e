"""The one exception root of :mod:`sim`.

Every error raised on purpose by the simulation derives from :class:`SimError`, so callers (the service
layer, the CLI) can catch the package's failures without catching programming errors.
"""

from __future__ import annotations

from sim.field_error import FieldError


class SimError(Exception):
    """Root of every error raised on purpose by :mod:`sim`."""


class InvalidParameterError(SimError, FieldError):
    """A parameter is missing, of the wrong type or out of its allowed range.

    ``field`` names the offending parameter (the JSON key the user wrote) and ``allowed`` describes the
    allowed range, so that an API can report both without parsing the message.
    """

"""MuJoCo's warnings as Python log records instead of a ``MUJOCO_LOG.TXT`` in the working directory.

MuJoCo's default handler prints each warning to stderr and appends it to ``MUJOCO_LOG.TXT`` in the current
directory, so a diverging episode would leave that file in whatever folder the user ran ``liveline`` from
(and in every Dask or pool worker's). The cell reports divergence itself (:mod:`sim.episode`), so the
warning text is diagnostic detail: it goes to the ``mujoco`` logger at WARNING level, which prints it on
stderr when the application configured no logging, like before, minus the file.
"""

from __future__ import annotations

import logging
import threading

import mujoco

LOGGER = logging.getLogger("mujoco")
_lock = threading.Lock()


def _log_warning(message: str) -> None:
    LOGGER.warning("%s", message)


def route_warnings_to_logging() -> bool:
    """Send MuJoCo's warnings to :data:`LOGGER` unless this process already installed its own handler.

    The handler is process-wide (``mju_user_warning``); an application that set one keeps it. Safe to call
    from any thread, any number of times. Returns whether :data:`LOGGER` now receives the warnings.
    """
    with _lock:
        current = mujoco.get_mju_user_warning()
        if current is None:
            mujoco.set_mju_user_warning(_log_warning)
            return True
        return current is _log_warning

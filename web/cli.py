"""The ``liveline`` command: the composition root of the API and the studio.

The server's CLI (:mod:`server.cli`) knows nothing of the studio; this module is the one place that puts
both together, so the import arrow runs web → server only. ``liveline serve`` (and ``python -m web.cli
serve``) starts the REST API and, unless ``--no-studio``, the viser studio over the same services.

The studio (viser, FastAPI, scikit-learn) is imported only when ``serve`` opens it: importing it costs about
4 s, which every other command, ``--help`` and every argparse error would otherwise pay.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import server.cli

if TYPE_CHECKING:
    from server.services import Services
    from web.studio import Studio


def start_studio(services: Services, *, host: str, port: int) -> Studio:
    """Open the studio over ``services`` on ``host:port`` (``serve`` chooses a loopback host)."""
    from web.studio import Studio  # lazily: module docstring

    return Studio(services, host=host, port=port).start()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``liveline`` console script; returns the exit code."""
    return server.cli.main(argv, start_studio=start_studio)


if __name__ == "__main__":
    sys.exit(main())

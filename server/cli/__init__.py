"""The server's command line (``python -m server.cli``), and the parser the ``liveline`` command extends.

Each command group lives in its own module with a ``register(subparsers)`` function; :func:`build_parser`
wires them together. The server never imports the studio: the composition root (``web.cli``) passes a
``start_studio`` to :func:`main` so that ``liveline serve`` opens the studio next to the API.
Errors raised on purpose by the packages (``SimError``, ``LearningError``, ``ServerError``) are printed as
one line on stderr with exit code 2; anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from server.cli import bench, experiments, lines, serve


def build_parser(*, start_studio: serve.StudioStarter | None = None) -> argparse.ArgumentParser:
    """The ``liveline`` parser; ``start_studio`` is what ``serve`` calls to open the studio (None: API only)."""
    parser = argparse.ArgumentParser(
        prog="liveline",
        description="LiveLine Studio: simulated live-line insertion cell, LVQ contact-state learning "
        "with fuzzy virtual data, REST API and browser studio.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    # In the order ``--help`` lists them.
    lines.register(sub)
    experiments.register(sub)
    serve.register(sub, start_studio=start_studio)
    bench.register(sub)
    return parser


def _expected_errors() -> tuple[type[BaseException], ...]:
    """Errors raised on purpose. Imported when a command ran: ``learning`` loads scikit-learn."""
    from learning.errors import LearningError
    from server.errors import ServerError
    from sim.errors import SimError

    return (SimError, LearningError, ServerError)


def main(argv: Sequence[str] | None = None, *, start_studio: serve.StudioStarter | None = None) -> int:
    """Run one command; returns the exit code (2 for an expected error, 130 on Ctrl-C)."""
    parser = build_parser(start_studio=start_studio)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except _expected_errors() as exc:
        print(f"liveline {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130

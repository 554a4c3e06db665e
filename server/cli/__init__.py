"""The ``liveline`` command line.

Each command group lives in its own module with a ``register(subparsers)`` function; ``main`` wires them
together. Errors raised on purpose by the packages (``SimError``, ``LearningError``, ``ServerError``) are
printed as one line on stderr with exit code 2; anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: Command modules, in the order ``--help`` lists them.
COMMAND_MODULES = (
    "server.cli.lines",
    "server.cli.experiments",
    "server.cli.study",
    "server.cli.serve",
    "server.cli.bench",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="liveline",
        description="LiveLine Studio: simulated live-line insertion cell, LVQ contact-state learning "
        "with fuzzy virtual data, REST API and browser studio.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _expected_errors() -> tuple[type[BaseException], ...]:
    from learning.errors import LearningError
    from sim.errors import SimError

    errors: list[type[BaseException]] = [SimError, LearningError]
    try:
        from server.errors import ServerError
    except ImportError:  # the server package may be absent in a trimmed install
        pass
    else:
        errors.append(ServerError)
    return tuple(errors)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except _expected_errors() as exc:
        print(f"liveline {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""The server's command line (``python -m server.cli``), and the parser the ``liveline`` command extends.

Each command group lives in its own module with a ``register(subparsers)`` function; :func:`build_parser`
wires them together. The server never imports the studio: the composition root (``web.cli``) passes a
``start_studio`` to :func:`main` so that ``liveline serve`` opens the studio next to the API.
Errors raised on purpose by the packages (``SimError``, ``LearningError``, ``ServerError``) are printed as
one line on stderr with exit code 2, naming the option the user typed (:data:`OPTION_NAMES` maps the
packages' field names to it). A failure of the machine (a full disk, a permission) is one line too, with
exit code 74 (sysexits' EX_IOERR); anything else is a bug and shows its traceback, with exit code 70
(EX_SOFTWARE), so a script can tell a crash from a command's own "no" (``insert``'s 1 for a failed insertion).
A closed stdout (``| head``) ends the command quietly with 141, as a Unix tool killed by SIGPIPE would.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Sequence
from importlib.metadata import version

from server.cli import bench, experiments, export, lines, serve, study


def build_parser(*, start_studio: serve.StudioStarter | None = None) -> argparse.ArgumentParser:
    """The ``liveline`` parser; ``start_studio`` is what ``serve`` calls to open the studio (None: API only)."""
    parser = argparse.ArgumentParser(
        prog="liveline",
        description="LiveLine Studio: simulated live-line insertion cell, LVQ contact-state learning "
        "with fuzzy virtual data, REST API and browser studio.",
        epilog="Exit codes: 0 done; 1 a command's own failure (insert: the insertion failed); 2 bad input "
        "(one line naming the option); 70 a bug (with its traceback); 74 a file or disk problem; "
        "130 interrupted; 141 stdout closed.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version('liveline-studio')}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    # In the order ``--help`` lists them.
    lines.register(sub)
    experiments.register(sub)
    study.register(sub)
    serve.register(sub, start_studio=start_studio)
    bench.register(sub)
    export.register(sub)
    return parser


#: Field names of the packages' errors → the ``liveline`` option that sets them, per command ("*": any
#: command). The one place where ``learning_rate: 0 is invalid`` becomes ``--lr: 0 is invalid``.
OPTION_NAMES: dict[str, dict[str, str]] = {
    "*": {
        "rate_hz": "--rate-hz",
        "deadband_force_N": "--deadband-N",
        "roll_source": "--roll-source",
        "roll_gain_deg_per_Nm": "--roll-gain-deg-per-Nm",
        "table_mode": "--table-mode",
        # The correction table's rows are built from the three step options (sim.correction_table).
        "rows": "--step-x-mm / --step-z-mm / --step-roll-deg",
        "learning_rate": "--lr",
        "n_prototypes": "--prototypes",
        "max_epochs": "--epochs",
        "algorithm": "--algorithm",
        "lr_schedule": "--lr-schedule",
        "n_samples": "--n",
    },
    "generate": {
        "line": "--target",
        "source": "--source",
        "calibration": "--calibration",
        "calibration_y": "--calibration",
    },
    "insert": {"line": "--line", "condition": "--condition"},
    "probe": {"line": "--line"},
    "sweep": {"line": "--line"},
    "paper": {"condition": "--condition"},
}


def error_text(command: str, exc: BaseException) -> str:
    """``str(exc)`` with a leading package field name replaced by the option of ``command`` that sets it."""
    text = str(exc)
    field = getattr(exc, "field", None)
    if isinstance(field, str) and text.startswith(f"{field}: "):
        option = OPTION_NAMES.get(command, {}).get(field) or OPTION_NAMES["*"].get(field)
        if option is not None:
            text = option + text[len(field) :]
    return text


def _expected_errors() -> tuple[type[BaseException], ...]:
    """Errors raised on purpose. Imported when a command ran: ``learning`` loads scikit-learn."""
    from learning.errors import LearningError
    from server.errors import ServerError
    from sim.errors import SimError

    return (SimError, LearningError, ServerError)


def main(argv: Sequence[str] | None = None, *, start_studio: serve.StudioStarter | None = None) -> int:
    """Run one command; returns the exit code (module docstring and ``--help``: 2 bad input, 70 a bug, 74 a
    file or disk problem, 130 Ctrl-C, 141 a closed stdout)."""
    parser = build_parser(start_studio=start_studio)
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe raises here, inside the handler, not at interpreter exit
        return code
    except _expected_errors() as exc:
        # A leading newline would be wrong on a clean line; bars are closed (cleared) before we get here.
        print(f"liveline {args.command}: error: {error_text(args.command, exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # Each experiment command says what an interrupt leaves behind (``interrupted`` default).
        note = getattr(args, "interrupted", None)
        note = f"; {note.format(out=getattr(args, 'out', ''))}" if note else ""
        print(f"liveline {args.command}: interrupted{note}", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (``| head``): point stdout at /dev/null so the interpreter's final flush does
        # not raise again, and exit without a traceback.
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):  # stdout is not a real file (tests capture it)
            pass
        finally:
            os.close(devnull)
        return 141
    except OSError as exc:  # after BrokenPipeError, which is one
        print(f"liveline {args.command}: error: {exc}", file=sys.stderr)
        return 74
    except Exception:
        traceback.print_exc()
        print(f"liveline {args.command}: internal error (a bug; the traceback above says where)", file=sys.stderr)
        return 70

"""Up-front checks of the experiment commands' options: argparse types and output paths.

Every check here runs before any simulation starts, so a typo in ``--out`` or a seed out of range costs
nothing instead of a two-minute probe. Errors name the option as the user typed it: argparse types raise
:class:`argparse.ArgumentTypeError` (argparse prints ``argument --seed: …`` and exits 2) and the path checks
raise :class:`server.errors.Invalid` with ``field`` = the option (the CLI prints one line, exit 2).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path

from server.errors import Invalid

#: Largest seed accepted anywhere; the same value as ``server.workflows.seeds.MAX_SEED`` (kept literal here
#: because importing the workflows would load numpy for every ``--help``; a test pins them equal).
MAX_SEED = 2**31 - 1
#: Largest correction step per event, mm or deg: the bound ``sim.correction_table.CorrectionTable`` puts on
#: every increment (a test pins them equal).
MAX_STEP = 5.0


def _named(name: str) -> Callable[[Callable[[str], object]], Callable[[str], object]]:
    """Give an argparse type function the name argparse prints in ``invalid <name> value: 'x'``."""

    def wrap(fn: Callable[[str], object]) -> Callable[[str], object]:
        fn.__name__ = name
        return fn

    return wrap


@_named("positive integer")
def positive_int(text: str) -> int:
    """An integer >= 1; raises ValueError (not an integer) or ArgumentTypeError (out of range)."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is out of range (allowed: integer >= 1)")
    return value


@_named("seed")
def seed(text: str) -> int:
    """A seed, 0..:data:`MAX_SEED`; raises ValueError (not an integer) or ArgumentTypeError (out of range)."""
    value = int(text)
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{value} is out of range (allowed: integer 0..{MAX_SEED})")
    return value


@_named("step")
def step(text: str) -> float:
    """A correction step per event, mm or deg, in [0, :data:`MAX_STEP`].

    The table's row for a class is ``−signs · step`` (``sim.correction_table``): the step is a magnitude, and a
    negative one would silently move *towards* the error, so it is refused here.
    """
    value = float(text)
    if not (math.isfinite(value) and 0.0 <= value <= MAX_STEP):
        raise argparse.ArgumentTypeError(f"{value:g} is out of range (allowed: 0..{MAX_STEP:g} per event)")
    return value


def _ensure_parent(path: Path, option: str) -> None:
    """Create ``path``'s parent directory (the command would create it anyway) or raise :class:`Invalid`."""
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise Invalid(
            f"cannot create the directory {parent} ({exc.strerror or exc})",
            field=option,
            allowed="a path whose parent directory exists or can be created",
        ) from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise Invalid(f"the directory {parent} is not writable", field=option, allowed="a writable directory")


def _check_file_target(path: Path, option: str) -> None:
    if path.is_dir():
        raise Invalid(f"{path} is a directory", field=option, allowed="a file path")
    if path.exists() and not path.is_file():
        raise Invalid(f"{path} is not a regular file", field=option, allowed="a regular file path")
    _ensure_parent(path, option)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _clash(a: Path, b: Path) -> bool:
    """True when ``a`` and ``b`` name one file (an existing file by inode, a new one by resolved path)."""
    return _same_file(a, b) or a.resolve() == b.resolve()


def output_pair(path: Path, option: str, *, inputs: Sequence[tuple[str, Path]] = ()) -> tuple[Path, Path]:
    """Check the ``.npz`` + ``.json`` pair ``path`` names (``x``, ``x.npz`` or ``x.json``) as an output.

    ``inputs`` are (option, path) of the pairs the command reads. Returns the (npz, json) paths; creates the
    parent directory. Raises :class:`Invalid` naming ``option`` when either file is a directory or not a
    regular file, the parent cannot be created or written, or the pair is one of ``inputs``.
    """
    from learning.safe_npz import file_pair  # numpy only when a command runs

    pair = file_pair(path)
    for target in pair:
        _check_file_target(target, option)
    for in_option, in_path in inputs:
        for target, source in zip(pair, file_pair(in_path), strict=True):
            if _clash(target, source):
                raise Invalid(
                    f"{target} is the same file as {in_option} {in_path}",
                    field=option,
                    allowed=f"a path other than {in_option}",
                )
    return pair


def output_file(path: Path, option: str, *, suffixes: Sequence[str], others: Sequence[tuple[str, Path]] = ()) -> None:
    """Check a single output file (e.g. ``--plot``): its suffix is one of ``suffixes``, it is not a directory,
    its parent can be created, and it is none of ``others`` ((option, path) the command also writes or reads).

    Raises :class:`Invalid` naming ``option``.
    """
    if path.suffix.lower() not in suffixes:
        raise Invalid(
            f"{path} does not end in {' or '.join(suffixes)}",
            field=option,
            allowed=f"a path ending in {' or '.join(suffixes)} (that is the format written)",
        )
    _check_file_target(path, option)
    for other_option, other in others:
        if _clash(path, other):
            raise Invalid(
                f"{path} is the same file as {other_option}", field=option, allowed=f"a path other than {other_option}"
            )


def output_dir(path: Path, option: str, *, files: Sequence[str] = ()) -> None:
    """Check (and create) an output directory; ``files`` are the names the command writes inside it.

    Raises :class:`Invalid` naming ``option`` when ``path`` is an existing non-directory, cannot be created
    or written, or one of ``files`` inside it is a directory.
    """
    if path.exists() and not path.is_dir():
        raise Invalid(f"{path} exists and is not a directory", field=option, allowed="a directory path")
    _ensure_parent(path / "x", option)
    for name in files:
        if (path / name).is_dir():
            raise Invalid(
                f"{path / name} is a directory", field=option, allowed=f"a directory where {name} can be written"
            )

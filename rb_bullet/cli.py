"""Shared command-line helpers: argument types and the one-line error exit.

The argument types parse the text, then check the value with
``core.checks``, the checks every parameter dataclass uses.

Bad input never reaches the user as a traceback: each command turns it into
one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .core.checks import integer, number


def die(msg: str, code: int = 2):
    """Print ``msg`` as one line on stderr and exit with ``code``."""
    print(f"error: {msg}", file=sys.stderr)
    raise SystemExit(code)


def check_new_file(path: str | None, flag: str, suffix: str | None = None) -> None:
    """Raise ValueError unless ``path`` (a file a command will write) can be created.

    Its folder must exist (nothing is created for it) and it must not be a folder;
    ``suffix`` (such as ``".mp4"``) is the required extension. None passes.
    """
    if path is None:
        return
    p = Path(path)
    if suffix is not None and p.suffix.lower() != suffix:
        raise ValueError(f"{flag} must name a {suffix} file, got {path}")
    if p.is_dir():
        raise ValueError(f"{flag} {path} is a folder, not a file")
    if not p.resolve().parent.is_dir():
        raise ValueError(f"{flag} {path}: parent folder {p.parent} does not exist")


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage block) and exit status 2."""

    def error(self, message: str):
        """One line on stderr, exit status 2 (argparse calls this on bad arguments)."""
        die(f"{self.prog}: {message}")


def finite_float(s: str) -> float:
    """A finite number."""
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {s!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {s!r}")
    return v


def _check(check, value, s: str, **rule):
    """``check(value, **rule)`` from ``core.checks``, its error as argparse's (quoting ``s``, as typed)."""
    try:
        return check(value, shown=s, **rule)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def pos_float(s: str) -> float:
    """A number > 0."""
    return _check(number, finite_float(s), s, lo=0.0, lo_open=True)


def _int(s: str) -> int:
    try:
        return int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {s!r}") from None


def pos_int(s: str) -> int:
    """An integer >= 1."""
    return _check(integer, _int(s), s, lo=1)


def nonneg_int(s: str) -> int:
    """An integer >= 0."""
    return _check(integer, _int(s), s, lo=0)

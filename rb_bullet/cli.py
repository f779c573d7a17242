"""Shared command-line helpers: argument types, output paths, folder locks and the one-line error exit.

The argument types parse the text, then check the value with
``core.checks``, the checks every parameter dataclass uses.

Bad input never reaches the user as a traceback: each command turns it into
one line on stderr and exit status 2. Every output path a command will write
is checked (its folder exists and can be written) before any work starts.
What a command does first (before these imports) is in ``rb_bullet.startup``.
"""
from __future__ import annotations

import argparse
import fcntl
import math
import os
import sys
import tempfile
from pathlib import Path

from .core.checks import brief, cut, integer, number

#: An error line is at most this long (values in it are cut shorter still).
MAX_LINE = 500


def die(msg: str, code: int = 2):
    """Print ``msg`` as one line on stderr and exit with ``code``."""
    line = " ".join(str(msg).split())
    print(f"error: {cut(line, MAX_LINE)}", file=sys.stderr)
    raise SystemExit(code)


def _writable_dir(folder: Path) -> str | None:
    """None when a file can be created in ``folder``, else why not (a probe file is made and removed)."""
    probe = None
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=str(folder))
        os.close(fd)
    except OSError as e:
        return e.strerror or str(e)
    finally:
        if probe is not None:
            os.unlink(probe)
    return None


def check_name(path: str, flag: str) -> None:
    """Raise ValueError when a part of ``path`` is longer than a file name may be (255 bytes), or ``path`` too long."""
    from .core.atomic import NAME_MAX

    raw = os.fsencode(path)
    if len(raw) >= 4096:
        raise ValueError(f"{flag}: the path is {len(raw)} bytes long, more than a path may be (4095)")
    for part in raw.split(b"/"):
        if len(part) > NAME_MAX:
            raise ValueError(f"{flag}: the name {os.fsdecode(part[:40])}... is {len(part)} bytes long, "
                             f"more than a file name may be ({NAME_MAX})")


#: What a figure file may be: the formats matplotlib writes that the docs use (``--figure``, ``--png``).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def check_new_file(path: str | None, flag: str, suffix: str | tuple[str, ...] | None = None) -> None:
    """Raise ValueError unless ``path`` (a file a command will write) can be created.

    Its folder must exist (nothing is created for it) and be writable, and the
    path must not be a folder; ``suffix`` (such as ``".mp4"``, or a tuple of
    them) is the required extension. None passes.
    """
    if path is None:
        return
    if path == "":
        raise ValueError(f"{flag} needs a file name, got an empty one")
    check_name(path, flag)
    p = Path(path)
    suffixes = (suffix,) if isinstance(suffix, str) else suffix
    if suffixes is not None and p.suffix.lower() not in suffixes:
        names = suffixes[0] if len(suffixes) == 1 else f"{', '.join(suffixes[:-1])} or {suffixes[-1]}"
        raise ValueError(f"{flag} must name a {names} file, got {path}")
    if p.is_dir():
        raise ValueError(f"{flag} {path} is a folder, not a file")
    parent = p.resolve().parent
    if not parent.is_dir():
        raise ValueError(f"{flag} {path}: parent folder {p.parent} does not exist")
    why = _writable_dir(parent)
    if why is not None:
        raise ValueError(f"{flag} {path}: cannot write in {parent}: {why}")


def check_new_dir(out: str, flag: str = "--out", parents: bool = False) -> Path:
    """Raise ValueError unless ``out`` can be an output folder: a folder already, or one whose parent exists.

    Nothing is created (``check_out_dir`` creates it); with ``parents`` the parent may be missing too.
    """
    if out == "":
        raise ValueError(f"{flag} needs a folder name, got an empty one")
    check_name(out, flag)
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{flag} {out} exists and is not a folder")
    if not parents and not p.parent.is_dir():
        raise ValueError(f"{flag} {out}: parent folder {p.parent} does not exist")
    return p


def check_out_dir(out: str, flag: str = "--out", parents: bool = False) -> Path:
    """The output folder ``out``, created if missing and checked writable; else ValueError.

    Its parent must exist, unless ``parents`` (a default such as
    ``runs/NAME``, whose ``runs/`` is made too).
    """
    p = check_new_dir(out, flag, parents)
    try:
        p.mkdir(parents=parents, exist_ok=True)
    except OSError as e:
        raise ValueError(f"{flag} {out} cannot be created: {e.strerror or e}") from None
    why = _writable_dir(p)
    if why is not None:
        raise ValueError(f"{flag} {out} cannot be written: {why}")
    return p


class FolderLock:
    """An exclusive lock on a folder (``flock`` on the folder itself: no lock file is left behind).

    ``FolderLock(path)`` takes the lock or raises ValueError when another
    process holds it (``wait=False``); ``wait=True`` blocks until it is free.
    The lock goes with the process: a killed holder frees it.
    """

    def __init__(self, path: str | Path, flag: str = "--out", wait: bool = False):
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(self._fd)
            raise ValueError(f"{flag} {path} is in use by another run; wait for it to end "
                             f"or choose another folder") from None
        except BaseException:
            os.close(self._fd)
            raise

    def release(self) -> None:
        """Drop the lock (closing the folder's descriptor)."""
        if self._fd is not None:
            os.close(self._fd)  # closing the last descriptor drops the flock
            self._fd = None

    def __enter__(self) -> "FolderLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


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
        raise argparse.ArgumentTypeError(f"not a number: {brief(s)}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {brief(s)}")
    return v


def _check(check, value, s: str, **rule):
    """``check(value, **rule)`` from ``core.checks``, its error as argparse's (quoting ``s``, as typed)."""
    try:
        return check(value, shown=cut(s), **rule)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def pos_float(s: str) -> float:
    """A number > 0."""
    return _check(number, finite_float(s), s, lo=0.0, lo_open=True)


def _int(s: str) -> int:
    try:
        return int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {brief(s)}") from None


def pos_int(s: str) -> int:
    """An integer >= 1."""
    return _check(integer, _int(s), s, lo=1)


def nonneg_int(s: str) -> int:
    """An integer >= 0."""
    return _check(integer, _int(s), s, lo=0)

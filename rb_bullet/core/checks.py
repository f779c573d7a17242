"""Parameter validation: the checks every parameter dataclass and command uses.

Each check returns the value in its plain type (``float``, ``int``, a numpy
array, the string) or raises ``error`` (``ValueError`` unless the caller
names a subclass, such as ``config.ScenarioError``) with one message that
names the parameter, the rule and the value, e.g. ``"F must be > 0, got
0"``. A command passes no ``name`` (argparse names the option itself) and
``shown``, the text as it was typed, so the message quotes the user.

A value in a message is quoted by ``brief``: bounded in depth and cut to
``MAX_SHOWN`` characters, since a value from a file or a command line can be
huge (a 200,000-element list, a 10,000-digit integer, an array nested
thousands deep); the message names it without repeating it.
"""
from __future__ import annotations

import math
import numbers
import reprlib
from typing import Any, Sequence

import numpy as np

#: Values quoted in error messages are cut to this many characters.
MAX_SHOWN = 80

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 6, 6, 4
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = MAX_SHOWN, MAX_SHOWN, MAX_SHOWN


def cut(text: str, limit: int = MAX_SHOWN) -> str:
    """``text`` cut to ``limit`` characters (an ellipsis marks the cut)."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def brief(value: Any, limit: int = MAX_SHOWN) -> str:
    """``repr(value)`` for an error message: bounded in depth and length (at most ``limit`` characters)."""
    try:
        text = _REPR.repr(value)
    except (RecursionError, ValueError):  # ValueError: an int too large to convert to text
        text = f"<{type(value).__name__}>"
    return cut(text, limit)


def _message(name: str, rule: str, why: str | None, got: Any) -> str:
    """``"<name> must be <rule> (<why>), got <got>"``, without the parts that are empty."""
    reason = f" ({why})" if why else ""
    return f"{name} must be {rule}{reason}, got {cut(str(got))}".lstrip()


def number(value: Any, name: str = "", *, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False, hi_open: bool = False, why: str | None = None,
           error: type[ValueError] = ValueError, shown: str | None = None) -> float:
    """A finite real number within optional bounds, as a float.

    Args:
        value: the value to check (a real number; not a bool).
        name: the parameter's name, first in the message.
        lo, hi: bounds; ``lo_open`` / ``hi_open`` exclude them.
        why: a reason added to a bound's message ("B must be > 1 (why), got 1").
        error: the exception type raised (a ValueError).
        shown: how to quote the value in a bound's message (default ``f"{value:g}"``).

    Returns:
        ``float(value)``.

    Raises:
        error: a non-number, a NaN or infinity, or a value outside the bounds.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise error(_message(name, "a number", None, brief(value)))
    try:
        v = float(value)
    except OverflowError:  # an integer beyond float's range
        raise error(_message(name, "finite", None, brief(value))) from None
    if not math.isfinite(v):
        raise error(_message(name, "finite", None, repr(v)))
    got = f"{v:g}" if shown is None else shown
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise error(_message(name, f"{'>' if lo_open else '>='} {lo:g}", why, got))
    if hi is not None and (v >= hi if hi_open else v > hi):
        raise error(_message(name, f"{'<' if hi_open else '<='} {hi:g}", why, got))
    return v


def _integer_rule(lo: int | None, hi: int | None) -> str:
    if hi is None:
        return {None: "an integer", 0: "a non-negative integer", 1: "a positive integer"}.get(
            lo, f"an integer >= {lo}")
    if lo is None:
        return f"an integer <= {hi}"
    return f"an integer in [{lo}, {hi}]"


def integer(value: Any, name: str = "", *, lo: int | None = None, hi: int | None = None,
            error: type[ValueError] = ValueError, shown: str | None = None) -> int:
    """An integer (an integral number, or a float with an integer value) within optional bounds, as an int.

    Args:
        value: the value to check (not a bool).
        name: the parameter's name, first in the message.
        lo, hi: inclusive bounds.
        error: the exception type raised (a ValueError).
        shown: how to quote the value in a bound's message (default ``str(int(value))``).

    Returns:
        ``int(value)``.

    Raises:
        error: a non-integer or a value outside the bounds.
    """
    integral = isinstance(value, numbers.Integral) or (isinstance(value, numbers.Real)
                                                        and float(value).is_integer())
    if isinstance(value, bool) or not integral:
        raise error(_message(name, "an integer", None, brief(value)))
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise error(_message(name, _integer_rule(lo, hi), None, brief(v) if shown is None else shown))
    return v


def vector(value: Any, shape: tuple[int, ...], name: str = "", *,
           error: type[ValueError] = ValueError) -> np.ndarray:
    """Finite numbers of the given shape, as a float array.

    Raises:
        error: something that is not numbers, of another shape, or not finite.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be numbers of shape {shape}, got {brief(value)}".lstrip()) from None
    if arr.shape != shape:
        raise error(f"{name} must have shape {shape}, got shape {arr.shape}: {brief(value)}".lstrip())
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} must be finite, got {brief(value)}".lstrip())
    return arr


def choice(value: Any, allowed: Sequence[str], name: str = "", *, error: type[ValueError] = ValueError) -> str:
    """One of the ``allowed`` strings.

    Raises:
        error: anything else; the message lists what is allowed.
    """
    if not isinstance(value, str) or value not in allowed:
        raise error(_message(name, f"one of {', '.join(allowed)}", None, brief(value)))
    return value

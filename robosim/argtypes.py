"""argparse ``type=`` callables for numeric options and name lists, shared by :mod:`robosim.cli`
and the benchmarks of ``perf/``: a bad value gets argparse's one line naming the option and what
it expected, and exit status 2, at parse time (before any long run), with no traceback."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable

from robosim.limits import parse_float, parse_int

#: The characters of a bad value a message shows (its two ends beyond this).
SHOWN_CHARS = 60


def shown(text: str) -> str:
    """``text`` quoted for a message, cut to its two ends beyond :data:`SHOWN_CHARS`: a
    100 kB argument gives a short line."""
    if len(text) <= SHOWN_CHARS:
        return repr(text)
    return f"{text[:40]!r}...[{len(text) - 55:,} characters]...{text[-15:]!r}"


def _number(text: str) -> float:
    """``text`` as a float (:func:`robosim.limits.parse_float`: ``1e5``, ``inf``; not
    ``1_000``), as every reader of numbers in text parses it."""
    try:
        return parse_float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {shown(text)}") from None


def positive_float(text: str) -> float:
    """``text`` as a finite number > 0 (metres, seconds); ``nan`` and ``inf`` are refused."""
    v = _number(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {shown(text)}")
    return v


def finite_float(text: str) -> float:
    """``text`` as a finite number."""
    v = _number(text)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {shown(text)}")
    return v


def int_at_least(minimum: int, what: str = "a whole number") -> Callable[[str], int]:
    """A callable reading a whole number ``>= minimum``; ``what`` names it in the message
    ("expected a seed >= 0, got '-1'")."""

    def parse(text: str) -> int:
        try:
            v = parse_int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a whole number, got {shown(text)}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected {what} >= {minimum}, got {shown(text)}")
        return v

    return parse


#: A count: steps, rounds, workers, pixels (>= 1).
positive_int = int_at_least(1)
#: A random seed (>= 0).
seed = int_at_least(0, "a seed")


def names_from(choices: Iterable[str]) -> Callable[[str], str]:
    """A callable reading a comma-separated list of names, each one of ``choices``: the text as
    given once every name is known ("unknown 'fog'; expected comma-separated names from: clean,
    noise" otherwise)."""
    known = tuple(choices)

    def parse(text: str) -> str:
        for name in text.split(","):
            if name not in known:
                raise argparse.ArgumentTypeError(
                    f"unknown {shown(name)}; expected comma-separated names from: "
                    f"{', '.join(known)}")
        return text

    return parse


def controllers(text: str) -> str:
    """``text``, a comma-separated list of controller names, as given once robosim's registry
    (:data:`robosim.control.CONTROLLERS`, read when called) knows every one; else the
    registry's message."""
    from robosim.control import CONTROLLERS  # here: the controllers import far more than this

    for name in text.split(","):
        try:
            CONTROLLERS.canonical(name)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return text

"""argparse ``type=`` callables for numeric options and name lists, shared by :mod:`robosim.cli`
and the benchmarks of ``perf/``: a bad value gets argparse's one line naming the option and what
it expected, and exit status 2, at parse time (before any long run), with no traceback."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable


def positive_float(text: str) -> float:
    """``text`` as a finite number > 0 (metres, seconds); ``nan`` and ``inf`` are refused."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def finite_float(text: str) -> float:
    """``text`` as a finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def int_at_least(minimum: int, what: str = "a whole number") -> Callable[[str], int]:
    """A callable reading a whole number ``>= minimum``; ``what`` names it in the message
    ("expected a seed >= 0, got '-1'")."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected {what} >= {minimum}, got {text!r}")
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
                    f"unknown {name!r}; expected comma-separated names from: {', '.join(known)}")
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

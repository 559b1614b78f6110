"""argparse ``type=`` callables for the benchmark scripts' numeric options.

A bad value gets argparse's one-line message naming the option and what it expected, and exit
status 2, at parse time: before any benchmark starts, with no traceback (the project's rule for
bad input; ``robosim/cli.py`` checks its own options the same way).

    from _args import positive_float, positive_int, seed
    ap.add_argument("--repeat", type=positive_int, default=3)

The scripts run as ``python perf/NAME.py``, so ``perf/`` is ``sys.path[0]`` and this module
imports as ``_args``. It imports nothing but the standard library at import time (robosim's
registry only when :func:`controllers` is called) and does nothing on import.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable


def _whole_number(text: str, minimum: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < minimum:
        raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, got {text!r}")
    return v


def int_at_least(minimum: int) -> Callable[[str], int]:
    """A ``type=`` callable for a whole number ``>= minimum`` (for an option whose floor is not
    0 or 1, such as a canvas size in pixels)."""

    def parse(text: str) -> int:
        return _whole_number(text, minimum)

    parse.__name__ = f"int_at_least_{minimum}"
    parse.__doc__ = f"``text`` as a whole number >= {minimum}, else ArgumentTypeError."
    return parse


def positive_int(text: str) -> int:
    """``text`` as a whole number >= 1 (a count: steps, rounds, repeats, frames, workers), else
    :class:`argparse.ArgumentTypeError` ("expected a whole number >= 1, got '0'")."""
    return _whole_number(text, 1)


def seed(text: str) -> int:
    """``text`` as a random seed, a whole number >= 0, else
    :class:`argparse.ArgumentTypeError`."""
    return _whole_number(text, 0)


def positive_float(text: str) -> float:
    """``text`` as a finite number > 0 (a physical quantity: metres, seconds), else
    :class:`argparse.ArgumentTypeError`; ``nan`` and ``inf`` are refused."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return v


def names_from(choices: Iterable[str]) -> Callable[[str], str]:
    """A ``type=`` callable for a comma-separated list of names, each one of ``choices``:
    the text as given once every name is known, else :class:`argparse.ArgumentTypeError`
    naming the unknown one and the choices."""
    known = tuple(choices)

    def parse(text: str) -> str:
        for name in text.split(","):
            if name not in known:
                raise argparse.ArgumentTypeError(
                    f"unknown {name!r}; expected comma-separated names from: {', '.join(known)}")
        return text

    return parse


def controllers(text: str) -> str:
    """A comma-separated list of controller names robosim knows (as ``robosim run
    --controller`` reads one: its registry, consulted when called), as given; else
    :class:`argparse.ArgumentTypeError` with the registry's message."""
    from robosim.control import CONTROLLERS

    for name in text.split(","):
        try:
            CONTROLLERS.canonical(name)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return text

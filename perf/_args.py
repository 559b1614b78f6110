"""argparse ``type=`` callables for the benchmark scripts' options.

A bad value gets argparse's one-line message naming the option and what it expected, and exit
status 2, at parse time: before any benchmark starts, with no traceback (the project's rule for
bad input). The numeric types are robosim's own (:mod:`robosim.argtypes`, those of its command
line); the name lists are the scripts' own.

    from _args import positive_float, positive_int, seed
    ap.add_argument("--repeat", type=positive_int, default=3)

The scripts run as ``python perf/NAME.py``, so ``perf/`` is ``sys.path[0]`` and this module
imports as ``_args``. It does nothing on import.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable

from robosim.argtypes import int_at_least, positive_float, positive_int, seed

__all__ = ["controllers", "int_at_least", "names_from", "positive_float", "positive_int", "seed"]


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

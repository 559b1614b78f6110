"""The schema of a trace file (``run --save-trace``): every key with its kind, shape rule and
range, checked on load (:func:`check_trace`) before any value is used, with one message naming
the file, the key and what was expected.

A shape rule is a tuple of axis lengths: a whole number, or a name (``"n"`` the readings,
``"s"`` the sonars, ``"b"`` the laser's beams) bound by the first key that has it and held by
every other. A key another part of robosim writes is one more row of :data:`TRACE_KEYS`
(``required=False`` for one that older traces lack). Keys not in the table are left unread.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from robosim.errors import UsageError

#: dtype kinds of each kind of key: numpy's ``dtype.kind`` letters.
_KINDS = {"float": "f", "int": "iu", "bool": "b", "str": "U"}
_KIND_WORDS = {"float": "floating-point numbers", "int": "whole numbers",
               "bool": "a true/false value", "str": "text"}


@dataclass(frozen=True)
class Key:
    """One key of a trace: ``kind`` (``float``, ``int``, ``bool``, ``str``), ``shape`` (see the
    module), whether it is ``required``, and for numbers the range its values take: ``low``
    (``None``: none), ``finite`` (no NaN or infinity), ``nan`` (NaN allowed, e.g. no
    command); ``json_object``: text that holds a JSON object."""

    name: str
    kind: str
    shape: tuple[int | str, ...] = ()
    required: bool = True
    low: float | None = None
    finite: bool = False
    nan: bool = True
    json_object: bool = False  #: text holding a JSON object (the world)


#: Every key of a trace, in the order :meth:`robosim.sim.trace.Trace.arrays` writes them.
TRACE_KEYS: tuple[Key, ...] = (
    Key("format", "int"),
    Key("robot_poses", "float", ("n", 3), finite=True),
    Key("sonar_poses", "float", ("n", "s", 3), finite=True),
    Key("ranges_m", "float", ("n", "s"), low=0.0, nan=False),  # inf: no echo
    Key("commands", "float", ("n", 2)),  # NaN where no command followed
    Key("world_json", "str", json_object=True),
    Key("base_dir", "str"),
    Key("walls_digest", "str"),
    Key("outcome", "str"),
    Key("success", "bool"),
    Key("sim_time_s", "float", low=0.0, finite=True),
    Key("path_length_m", "float", low=0.0, finite=True),
    Key("steps", "int", low=0),
    # Optional: each mover's pose per reading (worlds with movers), the believed pose per
    # reading (localization other than truth), which sonars each reading fused (the ring fired
    # in sequence), the laser's world pose and ranges per reading (a world with a laser; "b"
    # its beams; robosim.sim.trace checks both are there and the beams are the world's). The
    # walls' capsules (walls_a, walls_b, walls_radius) are checked with their digest by
    # robosim.sim.trace.
    Key("mover_states", "float", ("n", "m", 3), required=False, finite=True),
    Key("estimated_poses", "float", ("n", 3), required=False, finite=True),
    Key("fired", "bool", ("n", "s"), required=False),
    Key("laser_poses", "float", ("n", 3), required=False, finite=True),
    Key("laser_ranges_m", "float", ("n", "b"), required=False, low=0.0, nan=False),  # inf: none
    # Optional: each further robot's pose per reading (worlds with robots:, robosim.sim.robots).
    Key("robot_states", "float", ("n", "r", 3), required=False, finite=True),
)


def _shown_shape(shape: tuple[int, ...]) -> str:
    if len(shape) <= 6:
        return str(tuple(shape))
    return "(" + ", ".join(map(str, shape[:6])) + f", ... {len(shape)} axes)"


def _wanted(key: Key) -> str:
    if not key.shape:
        return f"a single value of {_KIND_WORDS[key.kind]}" if key.kind != "bool" \
            else _KIND_WORDS["bool"]
    return f"an array {tuple(key.shape)} of {_KIND_WORDS[key.kind]}".replace("'", "")


def check_trace(arrays: Mapping[str, Any], source: str, *,
                keys: tuple[Key, ...] = TRACE_KEYS) -> dict[str, np.ndarray]:
    """The arrays of ``keys`` from ``arrays`` (an ``np.load`` of a trace), each checked against
    its row: present if required, of its kind, of its shape (the named axes agreeing), its
    values in range; the readings ``n`` at most ``ROBOSIM_MAX_TRACE_READINGS``. Raises
    :class:`UsageError` naming ``source`` and the key."""
    from robosim.limits import LimitError, check

    def bad(name: str, msg: str) -> UsageError:
        return UsageError(f"{source}: not a robosim trace: {name}: {msg}")

    present = set(arrays.keys())
    out: dict[str, np.ndarray] = {}
    axes: dict[str, tuple[int, str]] = {}  # name -> (length, the key that bound it)
    for key in keys:
        if key.name not in present:
            if key.required:
                raise bad(key.name, f"missing (expected {_wanted(key)})")
            continue
        a = np.asarray(arrays[key.name])
        if a.dtype.kind not in _KINDS[key.kind] or a.ndim != len(key.shape):
            got = f"{a.dtype.name} of shape {_shown_shape(a.shape)}"
            raise bad(key.name, f"expected {_wanted(key)}, got {got}")
        for axis, (rule, length) in enumerate(zip(key.shape, a.shape, strict=True)):
            if isinstance(rule, int):
                if length != rule:
                    raise bad(key.name, f"expected {rule} along axis {axis}, got shape "
                                        f"{_shown_shape(a.shape)}")
            elif rule in axes and axes[rule][0] != length:
                n, by = axes[rule]
                raise bad(key.name, f"{length} along axis {axis}, but {by} has {n} "
                                    f"(shape {_shown_shape(a.shape)})")
            else:
                axes.setdefault(rule, (length, key.name))
        if key.kind in ("float", "int"):
            _check_values(key, a, bad)
        if key.json_object:
            try:
                ok = isinstance(json.loads(str(a)), dict)
            except (ValueError, RecursionError):
                ok = False
            if not ok:
                raise bad(key.name, "expected text holding a JSON object")
        out[key.name] = a
    n = axes.get("n", (0, ""))[0]
    try:
        check(f"{source}: a trace of", n, "ROBOSIM_MAX_TRACE_READINGS", unit="readings")
    except LimitError as exc:
        raise UsageError(str(exc)) from None
    return out


def _check_values(key: Key, a: np.ndarray, bad: Any) -> None:
    if a.size == 0:
        return
    if a.dtype.kind == "f":
        nan = np.isnan(a)
        if (key.finite or not key.nan) and nan.any():
            raise bad(key.name, "holds NaN")
        if key.finite and np.isinf(a).any():
            raise bad(key.name, "holds an infinity")
        if key.low is not None and (a[~nan] < key.low).any():
            raise bad(key.name, f"holds a value below {key.low:g}: {float(a[~nan].min()):g}")
    elif key.low is not None and (a < key.low).any():
        raise bad(key.name, f"holds a value below {key.low:g}: {int(a.min())}")

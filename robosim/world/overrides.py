"""``--set KEY=VALUE``: one world-file key replaced from the command line, then validated.

``KEY`` is the key's path as the world file's error messages print it: names joined by dots,
list items by ``[index]`` (``sonar.dropout``, ``grid.cell_size``, ``walls[0].thickness``).
``VALUE`` is read as YAML (``0.05`` a number, ``true`` a bool, ``dsmh`` a string, ``[1, 2]`` a
list). Missing mappings on the way are created (``--set sonar.dropout=0.05`` on a file with no
``sonar`` section). The result is validated by the world schema, so a bad key or value gets the
same message a world file would, prefixed with the ``--set`` that caused it.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from robosim.errors import WorldError
from robosim.world.loading import make_world, read_world_file
from robosim.world.schema import World

_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")
#: What a key looks like, for the messages that refuse one.
_KEY_FORM = ("expected names joined by dots, list items as [index] "
             "(e.g. sonar.dropout, walls[0].thickness)")


def parse_key(key: str) -> list[str | int]:
    """A world key's path as the world file's messages print it, split:
    ``"walls[0].thickness"`` -> ``["walls", 0, "thickness"]``; ``ValueError`` if empty or
    malformed. ``--set`` and the sweep spec's ``set`` both read their keys with it."""
    if not key:
        raise ValueError(f"empty key: {_KEY_FORM}")
    parts: list[str | int] = []
    for name in key.split("."):
        m = _PART.fullmatch(name)
        if m is None:
            raise ValueError(f"malformed key {key!r}: {_KEY_FORM}")
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


def parse_set(text: str) -> tuple[str, Any]:
    """``"KEY=VALUE"`` -> ``(KEY, value read as YAML)``; ``ValueError`` saying what is wrong."""
    key, eq, raw = text.partition("=")
    key = key.strip()
    if not eq:
        raise ValueError(f"expected KEY=VALUE (e.g. sonar.dropout=0.05), got {text!r}")
    parse_key(key)
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise ValueError(f"{key}: the value {raw!r} is not valid YAML: "
                         f"{getattr(exc, 'problem', exc)}") from None
    return key, value


def _label(key: list[str | int]) -> str:
    out = ""
    for p in key:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def apply_sets(data: Any, sets: Sequence[tuple[str, Any]], *, source: str) -> dict[str, Any]:
    """A deep copy of the world dict ``data`` with each ``(key, value)`` of ``sets`` applied in
    order. Raises :class:`WorldError` (source ``--set KEY=VALUE``) when the path cannot be
    followed: through a value that is not a mapping or a list, or past a list's end."""
    if not isinstance(data, dict):
        raise WorldError(source, "", f"expected a mapping of world keys, got {type(data).__name__}")
    out = copy.deepcopy(data)
    for key, value in sets:
        parts = parse_key(key)
        node: Any = out
        where = f"--set {key}={_show(value)}"
        for depth, p in enumerate(parts):
            last = depth == len(parts) - 1
            here = _label(parts[: depth + 1])
            if isinstance(p, int):
                if not isinstance(node, list):
                    raise WorldError(where, _label(parts[:depth]), "not a list, cannot index it")
                if p >= len(node):
                    raise WorldError(where, here, f"no such item: the list has {len(node)}")
            elif not isinstance(node, dict):
                raise WorldError(where, _label(parts[:depth]),
                                 f"not a mapping, cannot set {p!r} in it")
            if last:
                node[p] = value
            else:
                nxt = node[p] if isinstance(p, int) else node.get(p)
                if nxt is None:  # a section the file leaves out
                    nxt = {}
                    node[p] = nxt
                node = nxt
    return out


def _show(v: Any) -> str:
    return yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()


def load_world_with_sets(path: str | Path, sets: Sequence[tuple[str, Any]] = ()) -> World:
    """Load a world file (or bundled world) with ``sets`` applied (see the module's docstring),
    validated as a world file is. A failure at or under a key that a ``--set`` changed is
    reported as ``--set KEY=VALUE: key.path: message``."""
    data, source, base_dir = read_world_file(path)
    if not sets:
        return make_world(data, source, base_dir)
    new = apply_sets(data, sets, source=source)
    try:
        return make_world(new, source, base_dir)
    except WorldError as exc:
        for key, value in reversed(sets):
            label = _label(parse_key(key))
            if exc.path and (label == exc.path or label.startswith(exc.path + ".")
                             or label.startswith(exc.path + "[")
                             or exc.path.startswith(label + ".")
                             or exc.path.startswith(label + "[")):
                raise WorldError(f"--set {key}={_show(value)}", exc.path, exc.message) from None
        raise


def set_argument(text: str) -> tuple[str, Any]:
    """The ``--set`` option's argparse type: :func:`parse_set` with its error as argparse's."""
    import argparse

    try:
        return parse_set(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


__all__ = ["apply_sets", "load_world_with_sets", "parse_key", "parse_set",
           "set_argument"]

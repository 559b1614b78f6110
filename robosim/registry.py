"""Named registries (fusion rules, controllers, map formats), in the manner of Gymnasium's.

An entry is registered under a name, either as the object itself or as an entry point, a
``"package.module:attr"`` string, resolved (imported) when the entry is first used and kept
from then on: registering costs nothing, and a registry can list names whose modules were never
imported. A name registered twice is refused (:class:`~robosim.errors.RegistryError`), so that
one registration cannot silently replace another; so is an alias that shadows a name.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Iterator
from typing import Generic, TypeVar

from robosim.errors import RegistryError

T = TypeVar("T")


def load_entry_point(spec: str) -> object:
    """The object an entry point ``"package.module:attr"`` names (``attr`` may be dotted)."""
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise RegistryError(f"entry point {spec!r}: expected 'package.module:attr'")
    obj: object = importlib.import_module(module_name)
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise RegistryError(f"entry point {spec!r}: {module_name} has no {attr!r}") from None
    return obj


class Registry(Generic[T]):
    """Names to entries of one kind (``kind`` names it in messages, e.g. ``"fusion rule"``)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, T | str] = {}
        self._aliases: dict[str, str] = {}

    def register(self, name: str, entry: T | str, *, aliases: tuple[str, ...] = ()) -> None:
        """Register ``entry`` (an object or a ``"module:attr"`` string) under ``name`` and
        ``aliases``; :class:`RegistryError` if any of them is taken."""
        seen: set[str] = set()
        for key in (name, *aliases):
            if not isinstance(key, str) or not key:
                raise RegistryError(f"{self.kind} names must be non-empty strings, got {key!r}")
            if key in self._entries or key in self._aliases or key in seen:
                raise RegistryError(f"{self.kind} {key!r} is already registered")
            seen.add(key)
        if isinstance(entry, str) and ":" not in entry:
            raise RegistryError(f"{self.kind} {name!r}: entry point {entry!r}: expected "
                                "'package.module:attr'")
        self._entries[name] = entry
        for alias in aliases:
            self._aliases[alias] = name

    def unregister(self, name: str) -> None:
        """Remove ``name`` and its aliases (for tests and interactive sessions)."""
        key = self.canonical(name)
        del self._entries[key]
        for alias in [a for a, k in self._aliases.items() if k == key]:
            del self._aliases[alias]

    def canonical(self, name: str) -> str:
        """The registered name for ``name`` (an alias resolved); :class:`RegistryError`, with a
        suggestion, if it is unknown."""
        key = self._aliases.get(name, name)
        if key not in self._entries:
            known = sorted([*self._entries, *self._aliases])
            near = difflib.get_close_matches(str(name), known, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise RegistryError(f"unknown {self.kind} {name!r}{hint} "
                                f"(known: {', '.join(known)})")
        return key

    def get(self, name: str) -> T:
        """The entry for ``name`` (or an alias), its entry point imported on first use."""
        key = self.canonical(name)
        entry = self._entries[key]
        if isinstance(entry, str):
            entry = load_entry_point(entry)  # type: ignore[assignment]
            self._entries[key] = entry
        return entry  # type: ignore[return-value]

    def names(self) -> list[str]:
        """The registered names (not the aliases), sorted."""
        return sorted(self._entries)

    def all_names(self) -> list[str]:
        """The registered names and aliases, sorted."""
        return sorted([*self._entries, *self._aliases])

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self._aliases.get(name, name) in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self._entries)

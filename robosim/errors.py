"""The errors robosim raises for bad user input, in one place.

Each is a :class:`RobosimError` (a ``ValueError``) whose ``str()`` is one line that names what
is wrong and where; the command line prints it after ``robosim: error:`` and exits with
:data:`EXIT_BAD_INPUT`, with no traceback.
"""

from __future__ import annotations

#: The exit status of every command given bad input.
EXIT_BAD_INPUT = 2


class RobosimError(ValueError):
    """Bad input: a world file, a map, a data set, an argument. ``str()`` is the message."""


class UsageError(RobosimError):
    """Bad input found after argument parsing (a folder, a combination of options)."""


class WorldError(RobosimError):
    """An invalid world: ``str()`` is ``"<source>: <key path>: <what was expected>"``."""

    def __init__(self, source: str, path: str, message: str) -> None:
        self.source, self.path, self.message = source, path, message
        super().__init__(f"{source}: {path}: {message}" if path else f"{source}: {message}")


class MapError(RobosimError):
    """A map file that cannot be read: ``str()`` names the file and what is wrong."""


class BarnError(RobosimError):
    """A BARN data set that cannot be read: ``str()`` names the file and what is wrong."""


class RegistryError(RobosimError):
    """An unknown name asked of a registry, or a name registered twice."""


# --- experiments (robosim sweep, robosim report) -------------------------------------------------


class SpecError(RobosimError):
    """An invalid sweep spec: ``str()`` is ``"<spec file>: <key path>: <what was expected>"``."""

    def __init__(self, source: str, path: str, message: str) -> None:
        self.source, self.path, self.message = source, path, message
        super().__init__(f"{source}: {path}: {message}" if path else f"{source}: {message}")


class StoreError(RobosimError):
    """A results store that cannot be used (a folder, unwritable, not a robosim store)."""


class LogError(RobosimError):
    """A recorded robot log that cannot be read: ``str()`` names the file, the line and the field
    (``"<file>:<line>: <message> <field>: <what is wrong>"``), or the file and what is wrong."""

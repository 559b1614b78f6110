"""Which files a world may make robosim read: the confinement rule (``robosim limits`` names
its switch).

A world file from elsewhere (a download, a colleague's folder) must not make robosim read, and
quote in its errors or draw in its recordings, any file the user can read. So every path a world
names is resolved (``..`` and symbolic links followed) and must lie in a *root* folder or below:

- a robosim world file's ``map.file``: the world file's folder;
- a ROS map YAML's ``image``: the root of the world that names the YAML (its folder), or, for
  a YAML read outside any world (the Python API) or allowed outside it, the YAML's own folder;
- a Stage world file's ``include`` files and floor plan ``bitmap``: the Stage world's tree, the
  nearest folder, from the world file's own upwards, that holds a Stage include file (``*.inc``),
  else the world file's folder (see :func:`stage_root`).

``ROBOSIM_ALLOW_MAP_OUTSIDE=1`` lifts the rule. Messages name the paths, never contents.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator
from pathlib import Path

from robosim.errors import MapError
from robosim.limits import ALLOW_MAP_OUTSIDE_ENV, allowed_outside

__all__ = ["ALLOW_MAP_OUTSIDE_ENV", "allowed_outside", "confinement_root", "current_root",
           "outside", "outside_message", "stage_root"]


#: The root folder of the world being loaded (resolved), for readers a world calls without
#: passing it (a ROS map's reader is a registered ``reader(path)``); ``None`` outside a world.
_ROOT: contextvars.ContextVar[Path | None] = contextvars.ContextVar("robosim_world_root",
                                                                    default=None)


def outside(target: Path, root: Path) -> bool:
    """Whether ``target`` (links and ``..`` resolved) lies outside ``root`` (resolved);
    :class:`~robosim.errors.MapError` naming it when its links form a loop (nothing can be
    read there)."""
    try:
        t, r = Path(target).resolve(), Path(root).resolve()
    except RuntimeError:  # Python's name for a loop of symbolic links (ELOOP)
        raise MapError(f"{target}: a loop of symbolic links, not a file") from None
    return t != r and r not in t.parents


def outside_message(name: str, root: Path, what: str) -> str:
    """The message for ``name`` (as the file wrote it) lying outside ``root``; ``what`` names
    the root (``"the world file's folder"``)."""
    return (f"{name} lies outside {what} {Path(root).resolve()}; move it there, or set "
            f"{ALLOW_MAP_OUTSIDE_ENV}=1 to allow it")


def current_root() -> Path | None:
    """The root folder of the world being loaded, if any (see :func:`confinement_root`)."""
    return _ROOT.get()


@contextlib.contextmanager
def confinement_root(root: Path | None) -> Iterator[None]:
    """Within the block, readers a world calls confine the files they read to ``root``."""
    token = _ROOT.set(None if root is None else Path(root).resolve())
    try:
        yield
    finally:
        _ROOT.reset(token)


def stage_root(world_file: Path) -> Path:
    """The root of a Stage world file's tree: the nearest folder, from the world file's own
    upwards, holding a Stage include file (``*.inc``), else the world file's folder.

    Stage's own worlds keep their include files and ``bitmaps/`` in a ``worlds`` folder, and a
    world in a subfolder reaches them by ``..`` (``benchmark/hospital.world`` includes
    ``../map.inc``): a Stage user expects that tree to load. A world file that brings its own
    include files stops the search at its folder, so it cannot widen its own root; a world
    without any reaches up only to a folder that already holds Stage files."""
    start = Path(world_file).resolve().parent
    for folder in (start, *start.parents):
        try:
            if any(p.suffix == ".inc" and p.is_file() for p in folder.iterdir()):
                return folder
        except OSError:  # an unreadable folder holds nothing we may use
            continue
    return start

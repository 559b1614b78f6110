"""The example worlds shipped with the package (the paper's eleven scenes and others).

They are package data under ``robosim/data/worlds/`` and can be named without a path:
``paper/07`` (a unique prefix of a file name in a folder), ``paper/07_right_angle_and_z_wall``
or ``paper/07_right_angle_and_z_wall.yaml``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def bundled_root() -> Path:
    """The folder of the bundled worlds (inside the installed package)."""
    return Path(str(resources.files("robosim") / "data" / "worlds"))


def bundled_worlds() -> dict[str, Path]:
    """Every bundled world by its name (its path below :func:`bundled_root`, without
    ``.yaml``), sorted."""
    root = bundled_root()
    return {p.relative_to(root).with_suffix("").as_posix(): p
            for p in sorted(root.rglob("*.yaml"))}


def find_bundled(name: str) -> Path | None:
    """The bundled world ``name`` names (see the module's docstring), or ``None`` when it names
    none or more than one."""
    key = name[:-5] if name.endswith(".yaml") else name
    worlds = bundled_worlds()
    if key in worlds:
        return worlds[key]
    folder, _, stem = key.rpartition("/")
    hits = [p for k, p in worlds.items()
            if k.rpartition("/")[0] == folder and k.rpartition("/")[2].startswith(stem + "_")]
    return hits[0] if len(hits) == 1 else None

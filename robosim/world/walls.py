"""The wall geometry a world describes: its border, polylines, arcs, posts and map, as capsules."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from robosim import geometry
from robosim.errors import WorldError
from robosim.world.schema import Arc, Geometry

if TYPE_CHECKING:
    from pathlib import Path

    from robosim.world.maps import PlacedMap
    from robosim.world.schema import MapSpec, World

BORDER_RADIUS_M = 0.05  #: half-thickness of the arena's border walls, metres
ARC_SAGITTA_M = 0.01  #: largest gap between an arc and the chords that stand in for it, metres
#: The thickness of a polyline wall that gives none, metres.
DEFAULT_THICKNESS_M = 0.1


def arc_span_rad(arc: Arc) -> float:
    """The counter-clockwise sweep of an arc, radians in (0, 2 pi]; 0 when start == end."""
    d = arc.end - arc.start
    if d == 0:
        return 0.0
    s = d % 360.0
    return math.radians(360.0 if s == 0 else s)


def arc_points(arc: Arc) -> np.ndarray:
    """Chord end points ``(n + 1, 2)`` along an arc's centre line, metres, each chord's
    sagitta at most :data:`ARC_SAGITTA_M` (and at most a quarter turn)."""
    span = arc_span_rad(arc)
    step = min(2.0 * math.acos(max(0.0, 1.0 - ARC_SAGITTA_M / arc.radius)), math.pi / 2)
    n = max(1, math.ceil(span / step))
    t = math.radians(arc.start) + np.linspace(0.0, span, n + 1)
    cx, cy = arc.center
    return np.column_stack([cx + arc.radius * np.cos(t), cy + arc.radius * np.sin(t)])


def chain(pts: np.ndarray, radius: float, closed: bool = False) -> geometry.Capsules:
    b = np.roll(pts, -1, axis=0) if closed else pts[1:]
    a = pts if closed else pts[:-1]
    return geometry.Capsules(a, b, np.full(len(a), radius))


def build_geometry(w: World) -> Geometry:
    parts: list[geometry.Capsules] = []
    ends: list[tuple[int, str]] = []
    n = 0

    def add(c: geometry.Capsules, label: str) -> None:
        nonlocal n
        parts.append(c)
        n += len(c)
        ends.append((n, label))

    if w.arena.border:
        x0, y0, x1, y1 = w.arena.bounds
        add(
            chain(np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], float), BORDER_RADIUS_M,
                  True),
            "the arena border",
        )
    for i, wall in enumerate(w.walls):
        if wall.points is not None:
            r = (wall.thickness if wall.thickness is not None else DEFAULT_THICKNESS_M) / 2
            add(chain(np.array(wall.points, float), r, bool(wall.closed)), f"walls[{i}]")
        elif wall.arc is not None:
            add(chain(arc_points(wall.arc), wall.arc.thickness / 2), f"walls[{i}]")
        elif wall.circle is not None:
            c = np.array([wall.circle.center], float)
            add(geometry.Capsules(c, c, np.array([wall.circle.radius])), f"walls[{i}]")
    placed = None
    if w.map is not None:
        placed = w._cache.placed or load_placed_map(w.map, w.map_path, source=w.source,
                                                         root=w.base_dir)
        add(placed.capsules(), f"the map ({w.map.file})")
    return geometry.Capsules.concat(parts), ends, placed


def load_placed_map(spec: MapSpec, path: Path, *, source: str,
                    root: Path | None = None) -> PlacedMap:
    """The map ``spec`` names (its file at ``path``) read, cleaned and placed as its keys say
    (see :func:`robosim.world.maps.place_map`); the files the map itself names (a ROS map's
    image) must lie in ``root``, the world's folder (:mod:`robosim.world.confine`). Raises
    :class:`WorldError` for ``map.file`` naming ``source``, the world file."""
    from robosim.world import maps  # lazily: only worlds with a map need it
    from robosim.world.confine import confinement_root

    try:
        with confinement_root(root):  # None: a world dict of the Python API, not confined
            data = maps.read_map_data(path, spec.format)
    except ValueError as exc:
        raise WorldError(source, "map.file", str(exc)) from None
    return maps.place_map(
        data, cell_size_m=spec.cell_size, size_m=spec.size, origin_m=spec.origin,
        yaw_rad=None if spec.yaw is None else math.radians(spec.yaw),
        unknown_solid=spec.unknown == "solid", speckle_m2=spec.speckle)


def in_map_block(placed: PlacedMap | None, x: float, y: float) -> bool:
    """Whether (x, y), metres, lies in a blocked cell of the world's placed map."""
    return placed is not None and placed.blocked_at(x, y)



"""The wall geometry a world describes: its border, polylines, arcs, posts and map, as capsules."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from robosim import geometry
from robosim.errors import WorldError
from robosim.world.schema import Arc, Geometry

if TYPE_CHECKING:
    from robosim.world.schema import World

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
        W, H = w.arena.width, w.arena.height
        add(
            chain(np.array([(0, 0), (W, 0), (W, H), (0, H)], float), BORDER_RADIUS_M, True),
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
    occ = None
    if w.map is not None:
        from robosim.world import maps  # lazily: only worlds with a map need it

        try:
            occ = maps.read_map(w.map_path, w.map.format)
        except ValueError as exc:
            raise WorldError(w.source, "map.file", str(exc)) from None
        add(
            maps.occupancy_capsules(occ, cell_size_m=w.map.cell_size, origin_m=w.map.origin),
            f"the map ({w.map.file})",
        )
    return geometry.Capsules.concat(parts), ends, occ


def in_map_block(w: World, occ: np.ndarray | None, x: float, y: float) -> bool:
    """Whether (x, y) lies in a blocked cell of the world's map."""
    if occ is None or w.map is None:
        return False
    c = w.map.cell_size
    col = math.floor((x - w.map.origin[0]) / c)
    row = occ.shape[0] - 1 - math.floor((y - w.map.origin[1]) / c)
    return 0 <= row < occ.shape[0] and 0 <= col < occ.shape[1] and bool(occ[row, col])



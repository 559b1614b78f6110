"""The checks of a world that its schema cannot express: walls, controller, start, goal, map."""

from __future__ import annotations

import numpy as np

from robosim import geometry, pioneer
from robosim.errors import WorldError
from robosim.world.schema import World
from robosim.world.walls import arc_span_rad, build_geometry, in_map_block


def _check_controller(w: World) -> None:
    """The controller's type and params, checked by the controller registry."""
    from robosim import control

    kind = w.controller.type
    try:
        control.CONTROLLERS.canonical(kind)
    except ValueError as exc:
        raise WorldError(w.source, "controller.type", str(exc)) from None
    try:
        control.check_params(kind, dict(w.controller.params))
    except ValueError as exc:
        path, _, msg = str(exc).partition(": ")
        raise WorldError(w.source, path if msg else "controller.params", msg or str(exc)) from None


def check_world(w: World) -> None:
    """Semantic checks the schema cannot express; raises WorldError with the key path."""

    def err(path: str, msg: str) -> WorldError:
        return WorldError(w.source, path, msg)

    for i, wall in enumerate(w.walls):
        if wall.points is not None:
            pts = wall.points
            if len(pts) < 2:
                raise err(
                    f"walls[{i}].points", f"a polyline needs at least 2 points, got {len(pts)}"
                )
            if wall.closed and len(pts) < 3:
                raise err(f"walls[{i}].points", "a closed polyline needs at least 3 points")
            for j in range(len(pts) if wall.closed else len(pts) - 1):
                if pts[j] == pts[(j + 1) % len(pts)]:
                    k = (j + 1) % len(pts)
                    raise err(
                        f"walls[{i}].points[{k}]",
                        f"zero-length segment: repeats points[{j}] {list(pts[j])}",
                    )
        elif wall.arc is not None and arc_span_rad(wall.arc) == 0.0:
            raise err(f"walls[{i}].arc.end", f"equals start ({wall.arc.start}): an empty arc")
    _check_controller(w)
    if w.sonar.min_range >= w.sonar.max_range:
        raise err(
            "sonar.min_range",
            f"must be less than sonar.max_range ({w.sonar.max_range}), got {w.sonar.min_range}",
        )
    if w.map is not None and not w.map_path.is_file():
        raise err("map.file", f"map file not found: {w.map_path}")
    if w._cache.geom is None:  # built here, once the checks it needs have passed
        w._cache.geom = build_geometry(w)
    caps, _, placed = w._cache.geom
    x0, y0, x1, y1 = w.arena.bounds
    box = f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]"
    x, y, h = w.start_pose
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        raise err("start", f"({x}, {y}) lies outside the arena {box}")
    fp = pioneer.footprint_world(x, y, h)
    if len(caps) and geometry.polygon_clearance(fp, caps) < 0:
        p0, p1 = fp[:, None, :], np.roll(fp, -1, axis=0)[:, None, :]
        d = geometry.segment_segment_distance(p0, p1, caps.a[None], caps.b[None]).min(axis=0)
        k = int(np.argmin(d - caps.radius))
        raise err("start", f"the robot's footprint at ({x}, {y}) overlaps {w.wall_label(k)}")
    near = np.flatnonzero(np.hypot(*(caps.a - (x, y)).T) < pioneer.FOOTPRINT_RADIUS_M)
    inside = [k for k in near if geometry.point_in_polygon(caps.a[k], fp)]
    if inside or in_map_block(placed, x, y):
        what = w.wall_label(inside[0]) if inside else "a blocked cell of the map"
        raise err("start", f"the robot's footprint at ({x}, {y}) overlaps {what}")
    gx, gy = w.goal_xy
    what = f"({gx}, {gy})" if w.goal else f"the default goal ({gx}, {gy}), the top-right cell,"
    if not (x0 <= gx <= x1 and y0 <= gy <= y1):
        raise err("goal", f"{what} lies outside the arena {box}")
    if len(caps):
        d = geometry.point_segment_distance(np.array([gx, gy]), caps.a, caps.b) - caps.radius
        if d.min() < 0:
            raise err("goal", f"{what} lies inside {w.wall_label(int(np.argmin(d)))}")
    if in_map_block(placed, gx, gy):
        raise err("goal", f"{what} lies in a blocked cell of the map")



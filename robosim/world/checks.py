"""The checks of a world that its schema cannot express: walls, controller, start, goal, map."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from robosim import geometry, limits, pioneer
from robosim.errors import WorldError
from robosim.limits import MAX_COORD_M
from robosim.world.fleet import check_robots
from robosim.world.schema import World
from robosim.world.walls import ARC_SAGITTA_M, arc_span_rad, build_geometry, in_map_block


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


def _numbers(prefix: str, v: Any) -> Iterator[tuple[str, float]]:
    """(key path, number) for every number in the dumped value ``v``."""
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _numbers(f"{prefix}.{k}" if prefix else k, x)
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            yield from _numbers(f"{prefix}[{i}]", x)
    elif isinstance(v, (int, float)) and not isinstance(v, bool):
        yield prefix, float(v)


def _max_abs(v: Any) -> float:
    """The largest magnitude of the numbers in the dumped value ``v`` (those :func:`_numbers`
    yields; NaN counts as larger than any), 0 when there is none."""
    top = 0.0
    stack = [v]
    while stack:
        x = stack.pop()
        if isinstance(x, dict):
            stack.extend(x.values())
        elif isinstance(x, (list, tuple)):
            stack.extend(x)
        elif isinstance(x, (int, float)) and not isinstance(x, bool):
            a = abs(float(x))
            if not a <= top:  # NaN too: it is never <= anything
                top = a if a == a else math.inf
    return top


def _arc_chords(arc: Any) -> float:
    """How many chords :func:`~robosim.world.walls.arc_points` will make of ``arc``."""
    step = 2.0 * math.acos(max(0.0, 1.0 - ARC_SAGITTA_M / arc.radius)) if arc.radius else 0.0
    return arc_span_rad(arc) / min(step, math.pi / 2) if step > 0 else math.inf


def check_sizes(w: World) -> None:
    """The limits of :mod:`robosim.limits` a world can reach, checked before any wall, grid or
    buffer is built: coordinates, grid cells, echo memory, wall capsules."""
    def err(path: str, msg: str) -> WorldError:
        return WorldError(w.source, path, msg)

    spatial = w.model_dump(include={"arena", "start", "goal", "walls", "map"}, exclude_none=True)
    spatial.get("start", {}).pop("heading", None)
    spatial.get("map", {}).pop("yaw", None)
    spatial.get("map", {}).pop("speckle", None)
    # The paths are made only when a number is too large: walking a BARN world's ~50,000
    # numbers with their key paths cost 6 ms, the largest magnitude alone under 2 ms.
    if _max_abs(spatial) > MAX_COORD_M:
        for path, v in _numbers("", spatial):
            if abs(v) > MAX_COORD_M:
                raise err(path, f"{v:g} m is beyond the largest coordinate or length robosim "
                                f"takes, {MAX_COORD_M:g} m (`robosim limits`)")
    x0, y0, x1, y1 = w.arena.bounds
    cell = w.grid_cell_m
    try:
        limits.check_cell("a grid", cell)
        cells = limits.raster_cells(width_m=x1 - x0, height_m=y1 - y0, cell_m=cell)
        limits.check("a grid of", cells, "ROBOSIM_MAX_GRID_CELLS", unit="cells",
                     bytes_each=limits.GRID_BYTES_PER_CELL)
    except limits.LimitError as exc:
        raise err("grid.cell_size", f"{exc} (arena {x1 - x0:g} x {y1 - y0:g} m in cells of "
                                    f"{cell:g} m)") from None
    try:
        limits.check("an echo memory of", 3.0 / w.limits.dt, "ROBOSIM_MAX_ECHO_STEPS", unit="steps",
                     bytes_each=16 * 3 * 2 * 8)
    except limits.LimitError as exc:
        raise err("limits.dt", f"{exc} (3 s of steps of {w.limits.dt:g} s)") from None
    sonars = len(pioneer.SONAR_POSES)
    try:
        limits.check("a ring cast of", sonars * w.sonar.rays, "ROBOSIM_MAX_RAYS", unit="rays",
                     bytes_each=8 * 8)
    except limits.LimitError as exc:
        raise err("sonar.rays", f"{exc} ({sonars} sonars of {w.sonar.rays:,} rays)") from None
    n = 0.0
    for wall in w.walls:
        if wall.points is not None:
            n += len(wall.points)
        elif wall.arc is not None:
            n += _arc_chords(wall.arc)
        else:
            n += 1
    try:
        limits.check("walls of", n, "ROBOSIM_MAX_WALLS", unit="capsules")
    except limits.LimitError as exc:
        raise err("walls", str(exc)) from None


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
    check_sizes(w)  # after the controller: the grid's default cell is the controller's
    if w.sonar.min_range >= w.sonar.max_range:
        raise err(
            "sonar.min_range",
            f"must be less than sonar.max_range ({w.sonar.max_range}), got {w.sonar.min_range}",
        )
    if w.map is not None and not w.map_path.is_file():
        what = ("is a folder, not a map file" if w.map_path.is_dir() else
                "a symbolic link to no file (a loop, or its target missing)"
                if w.map_path.is_symlink() else "map file not found")
        raise err("map.file", f"{what}: {w.map_path}")
    if w._cache.geom is None:  # built here, once the checks it needs have passed
        _check_arcs_inside(w, err)  # before their chords are built: a 1e6 m arc is 2 M chords
        w._cache.geom = build_geometry(w)
    caps, _, placed = w._cache.geom
    x0, y0, x1, y1 = w.arena.bounds
    box = f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]"
    x, y, h = w.start_pose
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        raise err("start", f"({x}, {y}) lies outside the arena {box}")
    fp = pioneer.footprint_world(x, y, h)
    clear, k = geometry.polygon_nearest(fp, caps) if len(caps) else (math.inf, -1)
    if clear < 0:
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
    tol = w.limits.goal_tolerance
    if math.hypot(gx - x, gy - y) <= tol:  # would "succeed" in 0 steps
        raise err("goal", f"the start ({x}, {y}) is within goal_tolerance (limits.goal_tolerance, "
                          f"{tol:g} m) of {what}: the run would end before it begins")
    _check_walls_inside(w, caps, err)
    check_robots(w)  # the further robots' starts, goals, controllers (robosim.world.fleet)


def arc_extent(arc: Any) -> tuple[float, float, float, float]:
    """``(x_min, y_min, x_max, y_max)`` of an arc wall, metres, thickness included, computed
    from its centre, radius and sweep: its two ends and each axis direction it passes."""
    span = arc_span_rad(arc)
    a0 = math.radians(arc.start)
    angles = [a0, a0 + span]
    k = math.ceil(a0 / (math.pi / 2))
    while k * (math.pi / 2) <= a0 + span and len(angles) < 8:
        angles.append(k * (math.pi / 2))
        k += 1
    cx, cy = arc.center
    xs = [cx + arc.radius * math.cos(t) for t in angles]
    ys = [cy + arc.radius * math.sin(t) for t in angles]
    h = arc.thickness / 2
    return min(xs) - h, min(ys) - h, max(xs) + h, max(ys) + h


def _check_arcs_inside(w: World, err: Any) -> None:
    """The arena rule of :func:`_check_walls_inside` for arcs, from each arc's extent before
    any chord is built (the same message)."""
    x0, y0, x1, y1 = w.arena.bounds
    for i, wall in enumerate(w.walls):
        if wall.arc is None:
            continue
        lo_x, lo_y, hi_x, hi_y = arc_extent(wall.arc)
        if hi_x < x0 or lo_x > x1 or hi_y < y0 or lo_y > y1:
            raise err(f"walls[{i}]", f"lies wholly outside the arena [{x0:g}, {x1:g}] x "
                                     f"[{y0:g}, {y1:g}] (its extent [{lo_x:g}, {hi_x:g}] x "
                                     f"[{lo_y:g}, {hi_y:g}])")


def _check_walls_inside(w: World, caps: geometry.Capsules, err: Any) -> None:
    """Refuse a wall item (``walls[i]``) that lies wholly outside the arena: a typo in a
    coordinate, which the robot would never meet and the grid never see."""
    x0, y0, x1, y1 = w.arena.bounds
    items = w._geometry()[1]
    if not items:  # no wall at all (an arena without its border)
        return
    # Each item's capsules are a run [its start, its end); the runs follow one another. All
    # items at once (reduceat over the runs): one numpy call each instead of six per item, for
    # a BARN world's hundreds of walls 7 ms a world, a tenth of its run's CPU.
    runs = [(start, end, label) for (start, (end, label))
            in zip([0] + [e for e, _ in items[:-1]], items, strict=True) if end > start]
    if not runs:
        return
    first = np.array([s for s, _, _ in runs], dtype=np.int64)
    last = runs[-1][1]
    a, b, r = caps.a[:last], caps.b[:last], caps.radius[:last]
    r_max = np.maximum.reduceat(r, first)
    lo = np.minimum.reduceat(np.minimum(a, b), first, axis=0) - r_max[:, None]
    hi = np.maximum.reduceat(np.maximum(a, b), first, axis=0) + r_max[:, None]
    wall = np.array([label.startswith("walls[") for _, _, label in runs])
    out = wall & ((hi[:, 0] < x0) | (lo[:, 0] > x1) | (hi[:, 1] < y0) | (lo[:, 1] > y1))
    if out.any():
        i = int(np.argmax(out))
        raise err(runs[i][2], f"lies wholly outside the arena [{x0:g}, {x1:g}] x "
                              f"[{y0:g}, {y1:g}] (its extent [{lo[i, 0]:g}, {hi[i, 0]:g}] x "
                              f"[{lo[i, 1]:g}, {hi[i, 1]:g}])")

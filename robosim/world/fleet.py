"""The further robots of a world (``robots:``): each one's world as it sees it, the footprints
as capsules for the sensors, and the checks of the robots the schema cannot express.

A further robot is the world's robot model (``robot.footprint``, ``robot.sonars``, the drive's
limits) with its own start, goal, controller, rule and sonar section (:class:`~robosim.world.
schema.OtherRobot`). :func:`robot_view` gives the world as that robot runs it: the world's
walls, movers, grid and limits, with its own keys in place of the first robot's, no laser, no
further robots, and its pose known (``localization: truth``).
"""

from __future__ import annotations

import math

import numpy as np

from robosim import geometry
from robosim.errors import WorldError
from robosim.world.schema import Goal, Start, World


def robot_view(world: World, index: int) -> World:
    """The world as further robot ``index`` (0-based in ``world.robots``) runs it (see the
    module); the same walls (the copy shares the world's geometry)."""
    r = world.robots[index]
    x, y, h = r.start_pose
    update: dict = {"start": Start(x=x, y=y, heading=math.degrees(h)),
                    "goal": Goal(x=r.goal[0], y=r.goal[1]), "robots": [], "laser": None,
                    "localization": "truth"}
    if r.controller is not None:
        update["controller"] = r.controller
    if r.rule is not None:
        update["grid"] = world.grid.model_copy(update={"rule": r.rule})
    if r.sonar is not None:
        update["sonar"] = r.sonar
    return world.model_copy(update=update)


def placed_footprint(footprint_m: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    """The footprint polygon ``(k, 2)`` (robot frame, m) placed at ``pose`` (x m, y m, heading
    rad): ``(k, 2)`` world points."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    fx, fy = footprint_m[:, 0], footprint_m[:, 1]
    return np.stack([x + c * fx - s * fy, y + s * fx + c * fy], axis=1)


def footprints_capsules(footprint_m: np.ndarray, poses: np.ndarray) -> geometry.Capsules:
    """The outlines of robots of footprint ``footprint_m (k, 2)`` at ``poses (r, 3)`` as
    capsules of zero radius, ``k`` edges per robot in a row: what the sensors cast among.
    Each robot's edges are computed from its own pose alone (the same floats whichever other
    robots are given with it)."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    r, k = len(poses), len(footprint_m)
    if r == 0:
        return geometry.Capsules.empty()
    # math's cos and sin, one pose at a time: numpy's vector loops may round them otherwise
    # for another number of robots, and a replay must cast among the same edges.
    c = np.array([math.cos(t) for t in poses[:, 2].tolist()])[:, None]
    s = np.array([math.sin(t) for t in poses[:, 2].tolist()])[:, None]
    fx, fy = footprint_m[None, :, 0], footprint_m[None, :, 1]
    a = np.empty((r, k, 2))
    a[:, :, 0] = poses[:, 0:1] + c * fx - s * fy
    a[:, :, 1] = poses[:, 1:2] + s * fx + c * fy
    b = a[:, (np.arange(k) + 1) % k]
    return geometry.Capsules(a.reshape(-1, 2), b.reshape(-1, 2), np.zeros(r * k))


def _overlap(p: np.ndarray, q: np.ndarray) -> bool:
    """Whether the polygons ``p`` and ``q`` (world points) overlap or touch."""
    edges = geometry.Capsules(q, np.roll(q, -1, axis=0), np.zeros(len(q)))
    return (geometry.polygon_clearance(p, edges) <= 0.0 or geometry.point_in_polygon(p[0], q)
            or geometry.point_in_polygon(q[0], p))


def check_robots(w: World) -> None:
    """The checks of ``w.robots`` the schema cannot express: each start in the arena and clear
    of the walls and of every robot before it (the first robot's included), each goal in the
    arena and not inside a wall, its controller known with known params, its sonar's ranges
    ordered and fired all at once. Raises :class:`WorldError` naming ``robots[i].key``."""
    if not w.robots:
        return
    from robosim import control
    from robosim.world.robot import robot_shape

    shape = robot_shape(w.robot.footprint, None)
    caps = w.capsules()
    x0, y0, x1, y1 = w.arena.bounds
    box = f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]"
    placed = [placed_footprint(shape.footprint_m, w.start_pose)]
    tol = w.limits.goal_tolerance
    for i, r in enumerate(w.robots):
        def err(key: str, msg: str, i: int = i) -> WorldError:
            return WorldError(w.source, f"robots[{i}].{key}", msg)

        x, y, h = r.start_pose
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise err("start", f"({x}, {y}) lies outside the arena {box}")
        fp = placed_footprint(shape.footprint_m, (x, y, h))
        if len(caps) and geometry.polygon_nearest(fp, caps)[0] < 0:
            k = geometry.polygon_nearest(fp, caps)[1]
            raise err("start", f"the robot's footprint at ({x}, {y}) overlaps {w.wall_label(k)}")
        for j, other in enumerate(placed):
            if _overlap(fp, other):
                what = "the first robot" if j == 0 else f"robots[{j - 1}]"
                raise err("start", f"the robot's footprint at ({x}, {y}) overlaps {what}'s")
        placed.append(fp)
        gx, gy = r.goal
        if not (x0 <= gx <= x1 and y0 <= gy <= y1):
            raise err("goal", f"({gx}, {gy}) lies outside the arena {box}")
        if len(caps):
            d = geometry.point_segment_distance(np.array([gx, gy]), caps.a, caps.b) - caps.radius
            if d.min() < 0:
                raise err("goal", f"({gx}, {gy}) lies inside {w.wall_label(int(np.argmin(d)))}")
        if math.hypot(gx - x, gy - y) <= tol:
            raise err("goal", f"the start ({x}, {y}) is within goal_tolerance "
                              f"(limits.goal_tolerance, {tol:g} m) of ({gx}, {gy})")
        if r.controller is not None:
            try:
                control.CONTROLLERS.canonical(r.controller.type)
            except ValueError as exc:
                raise err("controller.type", str(exc)) from None
            try:
                control.check_params(r.controller.type, dict(r.controller.params))
            except ValueError as exc:
                path, _, msg = str(exc).partition(": ")
                raise err(path if msg else "controller.params", msg or str(exc)) from None
        s = r.sonar or w.sonar
        if s.min_range >= s.max_range:
            raise err("sonar.min_range",
                      f"must be less than sonar.max_range ({s.max_range}), got {s.min_range}")
        if s.fire_interval > 0:
            raise err("sonar.fire_interval",
                      f"a further robot's ring fires all at once (0), got {s.fire_interval:g}")

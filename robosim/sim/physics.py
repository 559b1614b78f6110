"""pymunk physics: static walls (capsules) and the Pioneer 2 DX as a differential-drive body.

The robot is a dynamic body with the P2DX's octagonal footprint. Each sub-step its velocity is set
from the (v, omega) command, as a differential drive with no lateral slip does; walls push back
through the contact solver. The sub-step is chosen so the body moves at most ``max_substep_m`` per
sub-step, far less than any wall's thickness or the robot's size, so it cannot pass through a wall.
Every begin-contact between the robot and a wall is recorded as a :class:`Collision`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pymunk

from robosim import pioneer
from robosim._jit import njit
from robosim.geometry import CapsuleIndex, Capsules, to_world
from robosim.sim.base import Collision, DriveLimits
from robosim.world.robot import PIONEER, RobotShape

if TYPE_CHECKING:
    from robosim.sim.movers import Movers

_ROBOT, _WALL, _MOVER = 1, 2, 3


@njit(cache=True)
def _footprint_clearance(body, cx, cy, th, radius, a, b, r):
    """Smallest distance between the outline of polygon ``body`` (robot frame) placed at pose
    (cx, cy, th) and capsule surfaces (m). A capsule whose surface is farther from the centre
    than ``radius`` (the polygon's reach) plus the best so far cannot be nearer: skipped. The
    capsule nearest the centre is measured first, so that the bound prunes the others from the
    start (in capsule order, every capsule nearer than the first ones would be measured)."""
    k = body.shape[0]
    n = a.shape[0]
    c, s = math.cos(th), math.sin(th)
    poly = np.empty((k, 2))
    for i in range(k):
        poly[i, 0], poly[i, 1] = to_world(cx, cy, c, s, body[i, 0], body[i, 1])
    bound = np.empty(n)
    first = 0
    for m in range(n):
        bound[m] = _pt_seg(cx, cy, a[m, 0], a[m, 1], b[m, 0], b[m, 1]) - r[m] - radius
        if bound[m] < bound[first]:
            first = m
    best = math.inf
    for q in range(-1, n):
        m = first if q < 0 else q
        if bound[m] >= best or (q == first):
            continue
        for i in range(k):
            p0x, p0y = poly[i, 0], poly[i, 1]
            p1x, p1y = poly[(i + 1) % k, 0], poly[(i + 1) % k, 1]
            d = _seg_seg(p0x, p0y, p1x, p1y, a[m, 0], a[m, 1], b[m, 0], b[m, 1]) - r[m]
            if d < best:
                best = d
    return best


@njit(cache=True)
def _footprint_clearance_indexed(body, cx, cy, th, radius, a, b, r, x0, y0, h, nx, ny, starts,
                                 items):
    """:func:`_footprint_clearance` through a :class:`~robosim.geometry.CapsuleIndex` (``x0``,
    ``y0``, ``h``, ``nx``, ``ny``, ``starts``, ``items``): the same value, measured over the
    capsules listed in the buckets of a square window round the centre, half a side ``L`` from
    the reach plus one bucket, doubled until the nearest found is within ``L - radius`` (every
    capsule the window's buckets do not list lies wholly outside the square, so no farther than
    ``L`` from the centre) or the window holds every bucket. A wall map of 16,000 capsules then
    costs what one of a few hundred does."""
    k = body.shape[0]
    c, s = math.cos(th), math.sin(th)
    poly = np.empty((k, 2))
    for i in range(k):
        poly[i, 0], poly[i, 1] = to_world(cx, cy, c, s, body[i, 0], body[i, 1])
    half = radius + h
    best = math.inf
    while True:
        i0 = min(max(int(math.floor((cx - half - x0) / h)), 0), nx - 1)
        i1 = min(max(int(math.floor((cx + half - x0) / h)), 0), nx - 1)
        j0 = min(max(int(math.floor((cy - half - y0) / h)), 0), ny - 1)
        j1 = min(max(int(math.floor((cy + half - y0) / h)), 0), ny - 1)
        for iy in range(j0, j1 + 1):
            for ix in range(i0, i1 + 1):
                cell = iy * nx + ix
                for q in range(starts[cell], starts[cell + 1]):
                    m = items[q]
                    bound = _pt_seg(cx, cy, a[m, 0], a[m, 1], b[m, 0], b[m, 1]) - r[m] - radius
                    if bound >= best:
                        continue
                    for i in range(k):
                        p0x, p0y = poly[i, 0], poly[i, 1]
                        p1x, p1y = poly[(i + 1) % k, 0], poly[(i + 1) % k, 1]
                        d = _seg_seg(p0x, p0y, p1x, p1y, a[m, 0], a[m, 1], b[m, 0],
                                     b[m, 1]) - r[m]
                        if d < best:
                            best = d
        if best <= half - radius or (i0 == 0 and j0 == 0 and i1 == nx - 1 and j1 == ny - 1):
            return best
        half *= 2.0


@njit(cache=True)
def _pt_seg(px, py, ax, ay, bx, by):
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    t = 0.0
    if den > 0.0:
        t = min(1.0, max(0.0, ((px - ax) * abx + (py - ay) * aby) / den))
    return math.hypot(px - ax - t * abx, py - ay - t * aby)


@njit(cache=True)
def _seg_seg(p0x, p0y, p1x, p1y, ax, ay, bx, by):
    def cross(ox, oy, ux, uy, vx, vy):
        return (ux - ox) * (vy - oy) - (uy - oy) * (vx - ox)

    d1 = cross(ax, ay, bx, by, p0x, p0y)
    d2 = cross(ax, ay, bx, by, p1x, p1y)
    d3 = cross(p0x, p0y, p1x, p1y, ax, ay)
    d4 = cross(p0x, p0y, p1x, p1y, bx, by)
    if d1 * d2 < 0.0 and d3 * d4 < 0.0:
        return 0.0
    return min(
        min(_pt_seg(p0x, p0y, ax, ay, bx, by), _pt_seg(p1x, p1y, ax, ay, bx, by)),
        min(_pt_seg(ax, ay, p0x, p0y, p1x, p1y), _pt_seg(bx, by, p0x, p0y, p1x, p1y)),
    )


#: From this many capsules on, the clearance is measured through a bucket index (below it,
#: over all capsules: a room's few hundred cost less than the index's bookkeeping).
INDEX_MIN_CAPSULES = 512


#: From this many capsules on, the pymunk space holds only the walls in a window round the
#: robot (:attr:`WINDOW_HALF_M`), moved as the robot goes. chipmunk's static tree is never
#: rebalanced, so adding a map's million wall capsules in the map's order took ~40 s of CPU
#: (a 5000 x 5000 map; `robosim limits` lists the sizes); below this the whole map costs under
#: a second.
WINDOW_MIN_CAPSULES = 100_000
#: Half the side of the square window of walls in the space (metres): a move of the window
#: adds the walls of a few square metres, every few metres the robot travels.
WINDOW_HALF_M = 4.0


def _wall_shape(static: pymunk.Body, a: np.ndarray, b: np.ndarray, r: float) -> pymunk.Shape:
    """The pymunk shape of one wall capsule (a circle when its ends coincide)."""
    if a[0] == b[0] and a[1] == b[1]:
        shape: pymunk.Shape = pymunk.Circle(static, float(r), offset=(a[0], a[1]))
    else:
        shape = pymunk.Segment(static, (a[0], a[1]), (b[0], b[1]), float(r))
    shape.collision_type = _WALL
    shape.friction = 0.5
    return shape


class Physics:
    """A pymunk space holding the walls (all, or a window of them round the robot on a map
    of :data:`WINDOW_MIN_CAPSULES` or more) and the robot."""

    def __init__(
        self,
        caps: Capsules,
        *,
        start_pose: tuple[float, float, float],
        limits: DriveLimits | None = None,
        max_substep_m: float = 0.01,
        shape: RobotShape | None = None,
    ) -> None:
        shape = shape or PIONEER
        #: The radius of the circle about the centre of rotation that holds the footprint, m.
        self.radius_m = shape.radius_m
        self.caps = caps
        self._index = CapsuleIndex.build(caps) if len(caps) >= INDEX_MIN_CAPSULES else None
        self.limits = limits or DriveLimits()
        self.max_substep_m = max_substep_m
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        static = self.space.static_body
        #: The walls in the space by capsule id, and the window's centre (x, y m), when only a
        #: window of them is (``None``: all of them, always).
        self._walls: dict[int, pymunk.Shape] = {}
        self._window: tuple[float, float] | None = None
        if self._index is not None and len(caps) >= WINDOW_MIN_CAPSULES:
            self._move_window(start_pose[0], start_pose[1])
        else:
            for a, b, r in zip(caps.a, caps.b, caps.radius, strict=True):
                self.space.add(_wall_shape(static, a, b, r))
        self._body_poly = np.ascontiguousarray(shape.footprint_m)
        verts = [tuple(v) for v in shape.footprint_m]
        moment = pymunk.moment_for_poly(pioneer.MASS_KG, verts)
        self.body = pymunk.Body(pioneer.MASS_KG, moment)
        x, y, th = start_pose
        self.body.position = (x, y)
        self.body.angle = th
        self.shape = pymunk.Poly(self.body, verts)
        self.shape.collision_type = _ROBOT
        self.shape.friction = 0.5
        self.space.add(self.body, self.shape)
        # The body's velocity setters called as the properties' own setters: `body.velocity =`
        # goes through pymunk's typing mixin's __setattr__ first, which only passes it on
        # (a microsecond per set, two sets per sub-step).
        self._set_velocity = type(self.body).velocity.fset
        self._set_angular_velocity = type(self.body).angular_velocity.fset
        self._read_pose()
        #: Clearance (m) of the footprint to the nearest wall, after the last step.
        self.clearance = self.clearance_m()
        self.time_s = 0.0
        self.v_mps = 0.0
        self.omega_radps = 0.0
        self.collisions: list[Collision] = []
        self.space.on_collision(_ROBOT, _WALL, begin=self._on_contact, pre_solve=self._touching)
        #: Normals (robot -> wall) of the contacts of the last sub-step: the drive does not push
        #: along them, as a robot whose bumper is pressed does not, so contact resolution is
        #: never fought by the motors and a wall can never be pushed through.
        self._normals: list[tuple[float, float]] = []
        #: The world's movers as kinematic bodies (:meth:`add_movers`), or ``None``.
        self.movers: Movers | None = None

    def add_movers(self, movers: Movers) -> None:
        """Put ``movers`` in the space as kinematic bodies, driven along their motions each
        sub-step; a contact with one is a collision of kind ``"mover"``."""
        self.movers = movers
        movers.attach(self.space, collision_type=_MOVER)
        self.space.on_collision(_ROBOT, _MOVER, begin=self._on_mover_contact,
                                pre_solve=self._touching)

    def _on_mover_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space,
                          data: object) -> None:
        self._on_contact(arbiter, space, data, kind="mover")

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object,
                    kind: str = "wall") -> None:
        pts = arbiter.contact_point_set.points
        if pts:
            p = pts[0].point_a
            self.collisions.append(Collision(self.time_s, float(p.x), float(p.y), kind))
        else:
            x, y = self.body.position
            self.collisions.append(Collision(self.time_s, float(x), float(y), kind))

    def _touching(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        n = arbiter.contact_point_set.normal
        self._normals.append((float(n.x), float(n.y)))

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x m, y m, heading rad) of the centre of rotation (read from the body after each
        step: only :meth:`step` moves it)."""
        return self._pose

    def _read_pose(self) -> None:
        x, y = self.body.position
        self._pose = (float(x), float(y), float(self.body.angle))

    def step(self, v_cmd_mps: float, omega_cmd_radps: float, dt_s: float) -> float:
        """Advance ``dt_s`` under a (v, omega) command, within the speed and acceleration limits.
        Returns the distance the centre travelled (m)."""
        lim = self.limits
        # Each clamped to [-bound, bound] in plain floats, written out (np.clip costs
        # microseconds, and four calls of a helper more than the rest of this arithmetic).
        b = lim.max_speed_mps
        v_cmd = min(max(float(v_cmd_mps), -b), b)
        b = lim.max_turn_rate_radps
        w_cmd = min(max(float(omega_cmd_radps), -b), b)
        b = lim.max_accel_mps2 * dt_s
        self.v_mps += min(max(v_cmd - self.v_mps, -b), b)
        b = lim.max_turn_accel_radps2 * dt_s
        self.omega_radps += min(max(w_cmd - self.omega_radps, -b), b)
        # The footprint's farthest point moves at most |v| + |omega| * R: far from every wall
        # one step is exact and safe; near one, sub-steps of at most max_substep_m.
        speed = abs(self.v_mps) + abs(self.omega_radps) * self.radius_m
        if self.clearance > speed * dt_s + 2.0 * self.max_substep_m:
            n = 1
        else:
            n = max(1, math.ceil(speed * dt_s / self.max_substep_m))
        movers = self.movers
        if movers is not None:
            n = max(n, movers.substeps(x_m=self._pose[0], y_m=self._pose[1], t_s=self.time_s,
                                       robot_speed_mps=speed, dt_s=dt_s,
                                       max_substep_m=self.max_substep_m))
        h = dt_s / n
        # The chord of the arc a differential drive follows at constant (v, omega) for h:
        # moving along it at constant velocity ends exactly where the arc does.
        wh = self.omega_radps * h
        if abs(wh) > 1e-9:
            fwd = self.v_mps * math.sin(wh) / wh
            side = self.v_mps * (1.0 - math.cos(wh)) / wh
        else:
            fwd, side = self.v_mps, 0.0
        if self._window is not None:
            self._keep_in_window(speed * dt_s)
        body = self.body
        travelled = 0.0
        # Only space.step moves the body: the position after one sub-step is the start of the
        # next, and the pose at the end (each read of body.position costs ~0.5 us); the first
        # sub-step starts at the pose read after the last step (the same floats).
        x1, y1, angle = self._pose
        for i in range(n):
            if i:
                angle = body.angle
            c, s = math.cos(angle), math.sin(angle)
            vx, vy = fwd * c - side * s, fwd * s + side * c
            for nx, ny in self._normals:
                into = vx * nx + vy * ny
                if into > 0.0:
                    vx, vy = vx - into * nx, vy - into * ny
            self._set_velocity(body, (vx, vy))
            self._set_angular_velocity(body, self.omega_radps if not self._normals else 0.0)
            self._normals = []
            x0, y0 = x1, y1
            if movers is not None:
                # At the physics' own clock: a sub-step's end time is the next one's start,
                # the same float, so each mover's state there is computed once.
                movers.drive(self.time_s, h, place=not i)
            self.space.step(h)
            self.time_s += h
            x1, y1 = body.position
            travelled += math.hypot(x1 - x0, y1 - y0)
        self._pose = (float(x1), float(y1), float(body.angle))
        self.clearance = self.clearance_m()
        return travelled

    def _keep_in_window(self, reach_m: float) -> None:
        """Move the window of walls when a wall the footprint may reach within ``reach_m``
        (metres) this step could lie outside it: every capsule touching the square of the
        robot's radius plus ``reach_m`` round its centre is then in the space."""
        x, y, _ = self._pose
        cx, cy = self._window  # type: ignore[misc]
        if max(abs(x - cx), abs(y - cy)) + self.radius_m + reach_m \
                + self.max_substep_m > WINDOW_HALF_M:
            self._move_window(x, y)

    def _move_window(self, x: float, y: float) -> None:
        """Hold in the space exactly the walls listed in the index's buckets that overlap the
        square of half side :data:`WINDOW_HALF_M` round (x, y), metres: walls leaving it are
        removed, walls entering it added in capsule order (the same every run)."""
        ix = self._index
        assert ix is not None
        h = WINDOW_HALF_M
        i0 = min(max(math.floor((x - h - ix.x0_m) / ix.bucket_m), 0), ix.nx - 1)
        i1 = min(max(math.floor((x + h - ix.x0_m) / ix.bucket_m), 0), ix.nx - 1)
        j0 = min(max(math.floor((y - h - ix.y0_m) / ix.bucket_m), 0), ix.ny - 1)
        j1 = min(max(math.floor((y + h - ix.y0_m) / ix.bucket_m), 0), ix.ny - 1)
        parts = [ix.items[ix.starts[j * ix.nx + i0]:ix.starts[j * ix.nx + i1 + 1]]
                 for j in range(j0, j1 + 1)]
        ids = np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)
        keep = set(ids.tolist())
        gone = [k for k in self._walls if k not in keep]
        if gone:
            self.space.remove(*(self._walls.pop(k) for k in gone))
        static, caps = self.space.static_body, self.caps
        new = [k for k in keep if k not in self._walls]
        for k in sorted(new):
            shape = _wall_shape(static, caps.a[k], caps.b[k], caps.radius[k])
            self._walls[k] = shape
            self.space.add(shape)
        self._window = (x, y)

    def clearance_m(self) -> float:
        """Distance from the robot's footprint to the nearest wall surface (m; <= 0: touching)."""
        caps = self.caps
        if len(caps.radius) == 0:  # the array's len: Capsules.__len__ is a Python call
            return math.inf
        x, y, th = self._pose
        ix = self._index
        if ix is not None:
            return float(_footprint_clearance_indexed(
                self._body_poly, x, y, th, self.radius_m, caps.a, caps.b,
                caps.radius, ix.x0_m, ix.y0_m, ix.bucket_m, ix.nx, ix.ny, ix.starts, ix.items))
        return float(_footprint_clearance(self._body_poly, x, y, th, self.radius_m,
                                          caps.a, caps.b, caps.radius))

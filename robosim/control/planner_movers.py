"""The planner's guard against movers: echoes that approach, and the way out of their path.

A static surface stays where it is; a mover's echo comes closer faster than the robot's own
motion explains. Each control step, for each sonar with an echo now and at the step before, the
guard compares the range with the distance from the sonar's present position to the point it
echoed from a step ago (what the range would be, had that point stayed): the difference per
second is the echo's **approach speed**, m/s. An echo is a **threat** when it approaches at
:data:`MIN_APPROACH_MPS` or more and lands in a cell the grid held empty (m_E >=
:data:`FRESH_EMPTY`) at the step before: something arrived where nothing was (the grid's K_EO,
read without the grid's option). A threat is taken to go on toward the sonar at its approach
speed (the only component one echo measures) and is remembered :data:`HOLD_S` seconds, carried
on at that velocity, so that a mover between two beams is not forgotten.

:meth:`MoverGuard.steer` then checks the planner's chosen direction: the robot turning onto it at
its top turn rate and driving it at top speed must keep :attr:`MoverGuard.margin_m` beyond its
footprint's radius from every threat for :attr:`MoverGuard.horizon_s` seconds. When it does not,
the guard takes the direction nearest the chosen one that does and that the local checks allow
(its next :data:`~robosim.control.planner.CHECK_M` free of obstacle cells, no echo just ahead of
the body); when none does, the allowed direction that keeps the largest gap. With no threat the
planner's choice is returned untouched. Plain numpy: a few threats by 16 directions by the
horizon's samples.

:class:`VelocityGuard` (``mover_vo_s``) guards the command instead of the direction: the same
tracks (only those with a fresh echo), each as a disc fit to its echoes (:func:`disc_of`),
and a small set of (speed, turn rate) commands, stop and reverse among them, rolled out
(:func:`rollout`) and scored by the planner's cost-to-go where they lead plus a penalty for
the margin they miss (:func:`rollout_gaps`). Plain numpy: 26 commands by the horizon's
samples by a few threats.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from robosim import pioneer
from robosim.control import steering
from robosim.control.base import Command, Observation
from robosim.evidence.base import E

#: m/s: the approach speed from which a fresh echo is a threat (sonar noise of 1 cm per reading
#: at 10 Hz makes about 0.14 m/s between two readings at most 5 sigma apart; a mover slower than
#: this is left to the planner's field).
MIN_APPROACH_MPS = 0.15
#: m/s: approach speeds are clipped to this (a beam that jumps from one surface to another is no
#: motion); twice the fastest DynaBARN tier's top speed.
MAX_APPROACH_MPS = 2.0
#: The empty mass from which the cell of an echo counts as empty at the step before.
FRESH_EMPTY = 0.5
#: m: a fresh echo joins the track whose last centroid lies this near (a step of a mover at
#: 2 m/s, and the spread of echoes over a 1 m disc's near face).
JOIN_M = 0.8
#: m: echoes nearer than this are tracked whether or not their cell was empty.
TRACK_RANGE_M = 3.0
#: s: the window of a track's centroids its velocity is fitted over, and the least span that
#: gives a velocity at all (else the track stands still).
TRACK_S = 1.0
TRACK_MIN_S = 0.3
#: s: how long a threat is remembered after its last sighting.
HOLD_S = 1.0
#: s: the step of the horizon's samples.
SAMPLE_S = 0.1


def approach_speeds(*, ranges_m: np.ndarray, poses: np.ndarray, prev_ranges_m: np.ndarray,
                    prev_poses: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per sonar: the approach speed of its echo, m/s (NaN without an echo now and a step
    before), and the echo points now, ``(n, 2)`` m (NaN without an echo)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    pts = poses[:, :2] + ranges_m[:, None] * np.column_stack([c, s])
    prev = prev_poses[:, :2] + prev_ranges_m[:, None] * np.column_stack(
        [np.cos(prev_poses[:, 2]), np.sin(prev_poses[:, 2])])
    stayed = np.hypot(prev[:, 0] - poses[:, 0], prev[:, 1] - poses[:, 1])
    ok = np.isfinite(ranges_m) & np.isfinite(prev_ranges_m)
    speed = np.where(ok, (stayed - np.where(ok, ranges_m, 0.0)) / dt_s, np.nan)
    pts[~np.isfinite(ranges_m)] = np.nan
    return speed, pts


def path_gaps(*, x_m: float, y_m: float, heading_rad: float, dirs: np.ndarray, speed_mps: float,
              turn_rate_radps: float, threats: np.ndarray, horizon_s: float,
              from_s: float = 0.0) -> np.ndarray:
    """Per direction of ``dirs`` (rad), the least distance (m) over ``horizon_s`` between the
    robot (turning onto the direction in place at ``turn_rate_radps``, then driving it at
    ``speed_mps``) and the threats ``(k, 4)`` (x, y, vx, vy: m, m/s, moving straight on),
    from ``from_s`` seconds on; ``inf`` without threats."""
    if len(threats) == 0:
        return np.full(len(dirs), np.inf)
    t = np.arange(0.0, horizon_s + 1e-9, SAMPLE_S)  # (m,)
    t = t[t >= from_s - 1e-9]
    turn_s = np.abs(steering.wrap_angle(dirs - heading_rad)) / max(turn_rate_radps, 1e-9)
    run = speed_mps * np.maximum(t[None, :] - turn_s[:, None], 0.0)  # (d, m)
    rx = x_m + run * np.cos(dirs)[:, None]
    ry = y_m + run * np.sin(dirs)[:, None]
    tx = threats[:, 0, None] + threats[:, 2, None] * t[None, :]  # (k, m)
    ty = threats[:, 1, None] + threats[:, 3, None] * t[None, :]
    d = np.hypot(rx[:, None, :] - tx[None], ry[:, None, :] - ty[None])  # (d, k, m)
    return d.min(axis=(1, 2))


class MoverGuard:
    """Threats from the echoes' approach speed, and the steering away from their path (see the
    module's docstring). ``horizon_s``: how far ahead the robot's and the threats' paths are
    checked, s (> 0); ``margin_m``: the gap kept beyond the footprint's radius, m (>= 0)."""

    def __init__(self, *, horizon_s: float, margin_m: float, need_fresh: bool = False) -> None:
        self.horizon_s = float(horizon_s)
        self.margin_m = float(margin_m)
        #: Whether a track is a threat only with an echo in a cell the grid held empty within
        #: its window (:data:`TRACK_S`): a wall's or a post's echo that slides as a beam
        #: sweeps it lands on cells already held occupied.
        self.need_fresh = bool(need_fresh)
        self._prev_empty: np.ndarray | None = None  # the grid's m_E at the step before
        # (t, x, y, fresh echoes) per step
        self._tracks: list[list[tuple[float, float, float, int]]] = []
        #: Diagnostics: steps on which the guard changed the planner's direction.
        self.overrides = 0

    def threats(self, obs: Observation) -> np.ndarray:
        """Update the tracks with this observation; the present threats, ``(k, 4)``: where
        they are now (m) and their velocity (m/s)."""
        ranges = np.asarray(obs.ranges_m, dtype=np.float64)
        poses = np.asarray(obs.sonar_poses, dtype=np.float64)
        grid = obs.grid
        t_now = float(obs.time_s)
        if self._prev_empty is not None:
            fin = np.isfinite(ranges)
            pts = (poses[fin, :2] + ranges[fin, None]
                   * np.column_stack([np.cos(poses[fin, 2]), np.sin(poses[fin, 2])]))
            cs = grid.cell_size_m
            col = np.floor((pts[:, 0] - grid.x_min_m) / cs).astype(int)
            row = np.floor((pts[:, 1] - grid.y_min_m) / cs).astype(int)
            ny, nx = self._prev_empty.shape
            inside = (row >= 0) & (row < ny) & (col >= 0) & (col < nx)
            fresh = np.zeros(len(pts), dtype=bool)
            fresh[inside] = self._prev_empty[row[inside], col[inside]] >= FRESH_EMPTY
            near = ranges[fin] <= TRACK_RANGE_M
            keep = near | fresh
            self._join(pts[keep], t_now, fresh[keep])
        self._prev_empty = np.array(grid.masses[..., E])
        self._tracks = [tr for tr in self._tracks if t_now - tr[-1][0] <= HOLD_S + 1e-9]
        out = []
        for tr in self._tracks:
            t_s, x_m, y_m, n_fresh = np.array(tr).T
            if self.need_fresh and not n_fresh.sum() > 0:
                continue
            vx = vy = 0.0
            if len(tr) >= 3 and t_s[-1] - t_s[0] >= TRACK_MIN_S - 1e-9:
                dt = t_s - t_s.mean()
                vx = float(np.dot(dt, x_m - x_m.mean()) / np.dot(dt, dt))
                vy = float(np.dot(dt, y_m - y_m.mean()) / np.dot(dt, dt))
                speed = math.hypot(vx, vy)
                if speed > MAX_APPROACH_MPS:
                    vx, vy = vx * MAX_APPROACH_MPS / speed, vy * MAX_APPROACH_MPS / speed
            # A static surface's echo stands still or slides along with the robot (a wall
            # beside it): neither is a mover.
            rvx = obs.v_mps * math.cos(obs.heading_rad)
            rvy = obs.v_mps * math.sin(obs.heading_rad)
            if (math.hypot(vx, vy) < MIN_APPROACH_MPS
                    or math.hypot(vx - rvx, vy - rvy) < MIN_APPROACH_MPS):
                continue
            age = t_now - t_s[-1]
            out.append((x_m[-1] + vx * age, y_m[-1] + vy * age, vx, vy))
        return np.array(out, dtype=np.float64).reshape(-1, 4)

    def _join(self, pts: np.ndarray, t_s: float, fresh: np.ndarray) -> None:
        """Add this step's echo points ``(k, 2)`` to the tracks: each to the track whose last
        centroid lies within :data:`JOIN_M`, else to a track of its own; a track keeps the
        centroid of its points per step over the last :data:`TRACK_S`, and how many of them
        were fresh (``fresh``, ``(k,)``: in a cell the grid held empty)."""
        groups: dict[int, list[np.ndarray]] = {}
        n_fresh: dict[int, int] = {}
        for p, f in zip(pts, fresh, strict=True):
            best, best_d = -1, JOIN_M
            for k, tr in enumerate(self._tracks):
                d = math.hypot(p[0] - tr[-1][1], p[1] - tr[-1][2])
                if d <= best_d:
                    best, best_d = k, d
            if best < 0:
                self._tracks.append([(t_s, float(p[0]), float(p[1]), 0)])
                best = len(self._tracks) - 1
            groups.setdefault(best, []).append(p)
            n_fresh[best] = n_fresh.get(best, 0) + int(f)
        for k, ps in groups.items():
            c = np.mean(ps, axis=0)
            tr = self._tracks[k]
            if tr[-1][0] == t_s:
                tr[-1] = (t_s, float(c[0]), float(c[1]), n_fresh[k])
            else:
                tr.append((t_s, float(c[0]), float(c[1]), n_fresh[k]))
            self._tracks[k] = [e for e in tr if t_s - e[0] <= TRACK_S + 1e-9]

    def steer(self, obs: Observation, best: float | None, dirs: np.ndarray) -> float | None:
        """The planner's choice ``best`` (rad; None: turn in place), or the direction of
        ``dirs`` the guard takes instead (see the module's docstring)."""
        threats = self.threats(obs)
        if len(threats) == 0:
            return best
        need = pioneer.FOOTPRINT_RADIUS_M + self.margin_m
        gaps = path_gaps(x_m=obs.x_m, y_m=obs.y_m, heading_rad=obs.heading_rad, dirs=dirs,
                         speed_mps=obs.max_speed_mps, turn_rate_radps=obs.max_turn_rate_radps,
                         threats=threats, horizon_s=self.horizon_s)
        if best is not None:
            i = int(np.argmin(np.abs(steering.wrap_angle(dirs - best))))
            if gaps[i] >= need:
                return best
        check = max(obs.grid.cell_size_m, 0.3)
        ok = steering.grid_free_length(obs, dirs, check, 0.0) >= check - 1e-9
        ok &= ~steering.echo_blocked(obs, dirs, pioneer.HALF_WIDTH_M,
                                     pioneer.FRONT_M + 0.1)
        safe = ok & (gaps >= need)
        self.overrides += 1
        if safe.any():
            ref = obs.heading_rad if best is None else best
            off = np.abs(steering.wrap_angle(dirs - ref))
            return float(dirs[np.flatnonzero(safe)[np.argmin(off[safe])]])
        if ok.any():
            # Nothing keeps the gap: the way that ends farthest from the threats.
            ends = path_gaps(x_m=obs.x_m, y_m=obs.y_m, heading_rad=obs.heading_rad, dirs=dirs,
                             speed_mps=obs.max_speed_mps, turn_rate_radps=obs.max_turn_rate_radps,
                             threats=threats, horizon_s=self.horizon_s, from_s=self.horizon_s)
            return float(dirs[np.flatnonzero(ok)[np.argmax(ends[ok])]])
        return best


#: The velocity guard's commands: fractions of the top speed (stop and reverse included: a
#: mover from the side is let pass by waiting, or backed away from) and of the top turn rate.
VO_SPEED_FRACTIONS = (1.0, 0.5, 0.0, -0.5, -1.0)
VO_TURN_FRACTIONS = (-1.0, -0.5, 0.0, 0.5, 1.0)
#: Cost (metres of the field's cost-to-go) per metre by which a command's least gap to a threat
#: falls short of the margin: a shortfall of 0.1 m outweighs 2 m of progress.
VO_THREAT_W = 20.0
#: s: how far along a command the remembered echoes are checked (the local check: no command
#: drives the footprint into an echo the field's cells are too coarse to hold).
VO_ECHO_S = 1.0
#: m: the footprint is taken as a disc of its radius plus this against the remembered echoes.
VO_ECHO_MARGIN_M = 0.05
#: m: the radii a disc fit to a mover's echoes is believed in (smaller: a post's or a wall's
#: slice; larger: echoes of more than one surface, or too short an arc).
DISC_MIN_M = 0.1
DISC_MAX_M = 1.0
#: m: the radius a mover is given when its echoes fit no disc.
DISC_FALLBACK_M = 0.3


def rollout(*, x_m: float, y_m: float, heading_rad: float, v_mps: float, omega_radps: float,
            v_cmd_mps: np.ndarray, omega_cmd_radps: np.ndarray, accel_mps2: float,
            turn_accel_radps2: float, horizon_s: float) -> np.ndarray:
    """Where the robot is, ``(c, m, 2)`` m, at the ``m`` samples ``SAMPLE_S, 2 SAMPLE_S, ...,
    horizon_s`` under each of ``c`` commands held constant (``v_cmd_mps``, ``omega_cmd_radps``,
    each ``(c,)``), from its velocity now (``v_mps``, ``omega_radps``) within the acceleration
    limits (m/s², rad/s²), as the physics moves it (unicycle, Euler steps of ``SAMPLE_S``)."""
    n = max(int(round(horizon_s / SAMPLE_S)), 1)
    c = len(v_cmd_mps)
    x = np.full(c, float(x_m))
    y = np.full(c, float(y_m))
    th = np.full(c, float(heading_rad))
    v = np.full(c, float(v_mps))
    w = np.full(c, float(omega_radps))
    dv, dw = accel_mps2 * SAMPLE_S, turn_accel_radps2 * SAMPLE_S
    out = np.empty((c, n, 2))
    for j in range(n):
        v = v + np.clip(v_cmd_mps - v, -dv, dv)
        w = w + np.clip(omega_cmd_radps - w, -dw, dw)
        th = th + w * SAMPLE_S
        x = x + v * np.cos(th) * SAMPLE_S
        y = y + v * np.sin(th) * SAMPLE_S
        out[:, j, 0], out[:, j, 1] = x, y
    return out


def rollout_gaps(paths: np.ndarray, threats: np.ndarray) -> np.ndarray:
    """Per command, the least distance (m) between its path ``(c, m, 2)`` (samples at
    ``SAMPLE_S``, ``2 SAMPLE_S``, ...) and the discs of the threats ``(k, 5)`` (centre x, y,
    velocity vx, vy, radius: m, m/s, m) carried on at their velocity to the same times;
    ``inf`` without threats."""
    if len(threats) == 0:
        return np.full(len(paths), np.inf)
    t = SAMPLE_S * np.arange(1, paths.shape[1] + 1)
    tx = threats[:, 0, None] + threats[:, 2, None] * t[None, :]  # (k, m)
    ty = threats[:, 1, None] + threats[:, 3, None] * t[None, :]
    d = np.hypot(paths[:, None, :, 0] - tx[None], paths[:, None, :, 1] - ty[None])
    return (d - threats[None, :, 4, None]).min(axis=(1, 2))


def fit_disc(pts: np.ndarray) -> tuple[float, float, float] | None:
    """The circle through the points ``(n, 2)`` m by least squares on its algebraic form
    (Kåsa's fit): centre and radius, m; None for fewer than 3 points or points on a line."""
    if len(pts) < 3:
        return None
    x, y = pts[:, 0], pts[:, 1]
    mx, my = x.mean(), y.mean()
    u, v = x - mx, y - my  # centred, for the conditioning
    a = np.column_stack([u, v, np.ones(len(u))])
    b = u * u + v * v
    sol, _, rank, _ = np.linalg.lstsq(a, b, rcond=None)
    if rank < 3:
        return None
    cx, cy = sol[0] / 2.0, sol[1] / 2.0
    r2 = sol[2] + cx * cx + cy * cy
    if not r2 > 0.0:
        return None
    return float(cx + mx), float(cy + my), math.sqrt(r2)


def disc_of(*, threat: np.ndarray, history: list[tuple[float, np.ndarray]], t_now_s: float,
            robot_xy: tuple[float, float]) -> tuple[float, float, float]:
    """A threat's disc: centre and radius (m) of :func:`fit_disc` on the echo points of the
    last :data:`TRACK_S` (``history``: (time s, points (n, 2) m) per step) that lie within
    :data:`JOIN_M` of the threat's point once carried on at its velocity to ``t_now_s``, when
    the fit's radius lies in [:data:`DISC_MIN_M`, :data:`DISC_MAX_M`] and its centre lies
    beyond the point from the robot (the echoes are of the near face); else the point,
    pushed :data:`DISC_FALLBACK_M` away from the robot, with that radius."""
    x, y, vx, vy = (float(v) for v in threat[:4])
    moved = [p + np.array([vx, vy]) * (t_now_s - t) for t, p in history if len(p)]
    if moved:
        pts = np.concatenate(moved)
        pts = pts[np.hypot(pts[:, 0] - x, pts[:, 1] - y) <= JOIN_M]
        fit = fit_disc(pts)
        if fit is not None and DISC_MIN_M <= fit[2] <= DISC_MAX_M:
            cx, cy, r = fit
            if (math.hypot(cx - robot_xy[0], cy - robot_xy[1])
                    > math.hypot(x - robot_xy[0], y - robot_xy[1])):
                return cx, cy, r
    bx, by = x - robot_xy[0], y - robot_xy[1]
    n = max(math.hypot(bx, by), 1e-9)
    return x + DISC_FALLBACK_M * bx / n, y + DISC_FALLBACK_M * by / n, DISC_FALLBACK_M


class VelocityGuard:
    """A guard over commands, not directions: velocity obstacles over a small set of (speed,
    turn rate) commands, stop and reverse among them. Threats are :class:`MoverGuard`'s tracks.
    The planner's command is kept when, held for ``horizon_s`` seconds, it keeps ``margin_m``
    beyond the footprint's radius from every threat; otherwise the guard commands the one of
    :data:`VO_SPEED_FRACTIONS` x :data:`VO_TURN_FRACTIONS` (and the planner's) of least cost:
    the field's cost-to-go (m) where the command leads, plus :data:`VO_THREAT_W` per metre its
    least gap to a threat falls short of the margin. Commands whose path crosses a cell the
    field cannot pass, leaves the grid, or brings the footprint into a remembered echo within
    :data:`VO_ECHO_S` are not taken."""

    def __init__(self, *, horizon_s: float, margin_m: float) -> None:
        self.horizon_s = float(horizon_s)
        self.margin_m = float(margin_m)
        self.tracker = MoverGuard(horizon_s=horizon_s, margin_m=margin_m, need_fresh=True)
        self._history: list[tuple[float, np.ndarray]] = []  # echo points near, per step
        #: Diagnostics: steps on which the guard replaced the planner's command.
        self.overrides = 0

    def discs(self, obs: Observation) -> np.ndarray:
        """Update the tracks and the echo history with this observation; the threats as
        discs, ``(k, 5)``: centre (m), velocity (m/s), radius (m) (:func:`disc_of`)."""
        threats = self.tracker.threats(obs)
        ranges = np.asarray(obs.ranges_m, dtype=np.float64)
        poses = np.asarray(obs.sonar_poses, dtype=np.float64)
        near = np.isfinite(ranges) & (ranges <= TRACK_RANGE_M)
        pts = poses[near, :2] + ranges[near, None] * np.column_stack(
            [np.cos(poses[near, 2]), np.sin(poses[near, 2])])
        t_now = float(obs.time_s)
        self._history = [(t, p) for t, p in self._history if t_now - t <= TRACK_S + 1e-9]
        self._history.append((t_now, pts))
        out = [(*disc_of(threat=th, history=self._history, t_now_s=t_now,
                         robot_xy=(obs.x_m, obs.y_m)), th) for th in threats]
        return np.array([(cx, cy, th[2], th[3], r) for cx, cy, r, th in out],
                        dtype=np.float64).reshape(-1, 5)

    def command(self, obs: Observation, cmd: Command, field: Callable[[], np.ndarray]) -> Command:
        """The planner's command ``cmd``, or the guard's instead; ``field()``: the planner's
        cost-to-go field (cost units of a cell's width, ``inf`` impassable), asked for only
        when a threat is in reach."""
        threats = self.discs(obs)
        if len(threats) == 0:
            return cmd
        vmax, wmax = obs.max_speed_mps, obs.max_turn_rate_radps
        vs = np.array([cmd.v_mps] + [f * vmax for f in VO_SPEED_FRACTIONS
                                     for _ in VO_TURN_FRACTIONS])
        ws = np.array([cmd.omega_radps] + [f * wmax for _ in VO_SPEED_FRACTIONS
                                           for f in VO_TURN_FRACTIONS])
        paths = rollout(x_m=obs.x_m, y_m=obs.y_m, heading_rad=obs.heading_rad, v_mps=obs.v_mps,
                        omega_radps=obs.omega_radps, v_cmd_mps=vs, omega_cmd_radps=ws,
                        accel_mps2=obs.max_accel_mps2,
                        turn_accel_radps2=obs.max_turn_accel_radps2, horizon_s=self.horizon_s)
        need = pioneer.FOOTPRINT_RADIUS_M + self.margin_m
        gaps = rollout_gaps(paths, threats)
        if gaps[0] >= need:
            return cmd
        f = field()
        grid = obs.grid
        cs = grid.cell_size_m
        ny, nx = f.shape
        col = np.floor((paths[..., 0] - grid.x_min_m) / cs).astype(np.int64)
        row = np.floor((paths[..., 1] - grid.y_min_m) / cs).astype(np.int64)
        inside = ((row >= 0) & (row < ny) & (col >= 0) & (col < nx)).all(axis=1)
        cost = np.full(len(vs), np.inf)
        vals = f[np.clip(row, 0, ny - 1), np.clip(col, 0, nx - 1)]  # (c, m)
        passable = inside & np.isfinite(vals).all(axis=1)
        cost[passable] = vals[passable, -1] * cs
        pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
        if len(pts):
            k = max(int(round(VO_ECHO_S / SAMPLE_S)), 1)
            # Per echo: a command may not bring it nearer than the footprint's disc, unless
            # it is there already and the command brings it no nearer (a wall alongside).
            now = np.hypot(pts[:, 0] - obs.x_m, pts[:, 1] - obs.y_m)  # (e,)
            d = np.hypot(paths[:, :k, None, 0] - pts[None, None, :, 0],
                         paths[:, :k, None, 1] - pts[None, None, :, 1]).min(axis=1)  # (c, e)
            into = ((d < pioneer.FOOTPRINT_RADIUS_M + VO_ECHO_MARGIN_M)
                    & (d < now[None, :] - 1e-3)).any(axis=1)
            cost[into] = np.inf
        if not np.isfinite(cost).any():
            return cmd
        score = cost + VO_THREAT_W * np.maximum(need - gaps, 0.0)
        i = int(np.argmin(score))
        if i == 0:
            return cmd
        self.overrides += 1
        return Command(float(vs[i]), float(ws[i]))

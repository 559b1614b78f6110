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
"""

from __future__ import annotations

import math

import numpy as np

from robosim import pioneer
from robosim.control import steering
from robosim.control.base import Observation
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

    def __init__(self, *, horizon_s: float, margin_m: float) -> None:
        self.horizon_s = float(horizon_s)
        self.margin_m = float(margin_m)
        self._prev_empty: np.ndarray | None = None  # the grid's m_E at the step before
        self._tracks: list[list[tuple[float, float, float]]] = []  # (t, x, y) per step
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
            self._join(pts[near | fresh], t_now)
        self._prev_empty = np.array(grid.masses[..., E])
        self._tracks = [tr for tr in self._tracks if t_now - tr[-1][0] <= HOLD_S + 1e-9]
        out = []
        for tr in self._tracks:
            t_s, x_m, y_m = np.array(tr).T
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

    def _join(self, pts: np.ndarray, t_s: float) -> None:
        """Add this step's fresh echo points ``(k, 2)`` to the tracks: each to the track whose
        last centroid lies within :data:`JOIN_M`, else to a track of its own; a track keeps the
        centroid of its points per step over the last :data:`TRACK_S`."""
        groups: dict[int, list[np.ndarray]] = {}
        for p in pts:
            best, best_d = -1, JOIN_M
            for k, tr in enumerate(self._tracks):
                d = math.hypot(p[0] - tr[-1][1], p[1] - tr[-1][2])
                if d <= best_d:
                    best, best_d = k, d
            if best < 0:
                self._tracks.append([(t_s, float(p[0]), float(p[1]))])
                best = len(self._tracks) - 1
            groups.setdefault(best, []).append(p)
        for k, ps in groups.items():
            c = np.mean(ps, axis=0)
            tr = self._tracks[k]
            if tr[-1][0] == t_s:
                tr[-1] = (t_s, float(c[0]), float(c[1]))
            else:
                tr.append((t_s, float(c[0]), float(c[1])))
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

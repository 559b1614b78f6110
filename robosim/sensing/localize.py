"""A pose correction from the sonars: correlative scan-to-map matching against the robot's own
evidence grid (``localization: sonar``), as Karto's and Hector's matchers do for a laser.

The map is an evidence grid like the robot's, built from the estimates (:class:`SonarCorrector`
keeps its own). Its score field is each cell's BetP(O) = m_O + m_U / 2 (1 on an obstacle, 0 on
known free space, 1/2 where nothing is known), spread to the cells round each obstacle
(:func:`score_field`: a wall's arc in the grid is a cell or two off where an echo meets it, so
a point near a wall scores nearly as one on it).
The scan is a window of recent echoes, each the point at its range on its sonar's axis, held
in the frame of the estimated pose (:class:`SonarCorrector`). :func:`match_scan` tries every
pose of a window round the prior (x, y on a lattice of ``step_xy_m``, heading of
``step_th_rad``), scores each as the mean field value under the echo points (bilinear) less a
prior penalty ``prior_weight * ((dx^2 + dy^2) / window_xy^2 + dth^2 / window_th^2)``, and keeps
the best: a correction only where the echoes say more than the odometry. Half of it is applied
(``gain``), and a map cell is matched as it was when first known (``hold_below_unknown``): the
map is the corrector's own, made from its estimates, and over 100 m a match against the cells
as they are now locked onto the map's own drift (docs/sensing.md, measured).

Why correlative matching rather than a particle filter: the grid is the robot's own, so there is
no fixed map to spread particles over, and a matcher's cost is bounded and the same every call
(the window's poses times the points), which a step budget needs; its answer is deterministic,
so a run stays reproducible bit for bit without drawing from the run's generator.

:func:`match_scan` is compiled; :func:`match_scan_numpy` is its numpy twin (the same lattice and
formulas, vectorised), tested to agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robosim._jit import njit
from robosim.geometry import poses_to_world
from robosim.sensing.odometry import DeadReckoning, OdometryParams


@dataclass(frozen=True)
class MatchParams:
    """The search of :func:`match_scan` (metres, radians) and when a correction is tried."""

    #: Half width of the x and y search, m, and its lattice step.
    window_xy_m: float = 0.15
    step_xy_m: float = 0.05
    #: Half width of the heading search, rad, and its step.
    window_th_rad: float = math.radians(4.0)
    step_th_rad: float = math.radians(1.0)
    #: The weight of the prior's penalty at the window's edge (score units, 0..1).
    prior_weight: float = 0.2
    #: Fewer echo points than this: no correction.
    min_points: int = 24
    #: Readings matched together, one correction each time so many are queued.
    every_steps: int = 5
    #: The cell of the corrector's own map, m (``None``: the robot's grid's).
    map_cell_m: float | None = None
    #: The range error of the corrector's map's inverse model, m (``None``: the robot's
    #: model's): the thickness of the band an echo puts its obstacle mass on.
    map_eps_m: float | None = None
    #: Each echo is also scored at the point this much nearer along its beam (m), which the
    #: sonar says is free: its score is the map's there subtracted, so the echo must meet the
    #: near edge of an obstacle band, not any of it (0: not scored).
    edge_m: float = 0.0
    #: A map cell is matched against as it was when its unknown mass first fell below this
    #: (``None``: as it is now): the map the estimate is matched against stays the one made
    #: when the cell was first seen, instead of following the estimate's later errors.
    hold_below_unknown: float | None = 0.5
    #: The share of the match's correction applied (1: all of it): each match's own error,
    #: fused into the map it is matched against next, is then passed on damped.
    gain: float = 0.5

    def __post_init__(self) -> None:
        for name in ("window_xy_m", "step_xy_m", "window_th_rad", "step_th_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"MatchParams: {name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.prior_weight) and self.prior_weight >= 0.0):
            raise ValueError(f"MatchParams: prior_weight must be >= 0, got {self.prior_weight!r}")
        if self.map_cell_m is not None and not (math.isfinite(self.map_cell_m)
                                                and self.map_cell_m > 0.0):
            raise ValueError(f"MatchParams: map_cell_m must be None or finite and > 0, got "
                             f"{self.map_cell_m!r}")
        if self.map_eps_m is not None and not (math.isfinite(self.map_eps_m)
                                               and self.map_eps_m > 0.0):
            raise ValueError(f"MatchParams: map_eps_m must be None or finite and > 0, got "
                             f"{self.map_eps_m!r}")
        if self.hold_below_unknown is not None and not 0.0 < self.hold_below_unknown <= 1.0:
            raise ValueError(f"MatchParams: hold_below_unknown must be None or in (0, 1], got "
                             f"{self.hold_below_unknown!r}")
        if not (math.isfinite(self.gain) and 0.0 < self.gain <= 1.0):
            raise ValueError(f"MatchParams: gain must be in (0, 1], got {self.gain!r}")
        if not (math.isfinite(self.edge_m) and self.edge_m >= 0.0):
            raise ValueError(f"MatchParams: edge_m must be >= 0, got {self.edge_m!r}")
        for name in ("min_points", "every_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"MatchParams: {name} must be an integer >= 1, got {v!r}")


def score_field(masses: np.ndarray) -> np.ndarray:
    """The field a scan is scored on, ``(ny, nx)``: BetP(O) of each cell, raised to 0.7 of a
    side neighbour's and 0.5 of a diagonal neighbour's when those are higher (outside the grid:
    unknown, 1/2)."""
    m = np.asarray(masses, dtype=np.float64)
    b = m[..., 1] + 0.5 * m[..., 2]
    p = np.pad(b, 1, constant_values=0.5)
    ny, nx = b.shape
    out = b.copy()
    for di, dj, w in ((-1, 0, 0.7), (1, 0, 0.7), (0, -1, 0.7), (0, 1, 0.7),
                      (-1, -1, 0.5), (-1, 1, 0.5), (1, -1, 0.5), (1, 1, 0.5)):
        np.maximum(out, w * p[1 + di:1 + di + ny, 1 + dj:1 + dj + nx], out=out)
    return out


def _lattice(window: float, step: float) -> np.ndarray:
    k = int(math.floor(window / step + 1e-9))
    return np.arange(-k, k + 1) * step


@njit(cache=True, inline="always")
def _sample(field, fx, fy):
    """Bilinear value of ``field`` at fractional cell coordinates (fx, fy) (cell centres at
    integers); unknown (1/2) outside."""
    ny, nx = field.shape
    j0 = math.floor(fx)
    i0 = math.floor(fy)
    if j0 < 0 or i0 < 0 or j0 + 1 >= nx or i0 + 1 >= ny:
        return 0.5
    tx, ty = fx - j0, fy - i0
    return ((field[i0, j0] * (1.0 - tx) + field[i0, j0 + 1] * tx) * (1.0 - ty)
            + (field[i0 + 1, j0] * (1.0 - tx) + field[i0 + 1, j0 + 1] * tx) * ty)


@njit(cache=True)
def _search(field, x_min, y_min, cs, pts, px, py, pth, dxs, dths, win_xy, win_th, weight,
            near, near_field, use_near):
    """The best (score, dx, dy, dth) over the lattice, and the prior's score (dx = dy = dth =
    0), as :func:`match_scan_numpy` computes them; ties keep the first in lattice order
    (heading, then x, then y, each ascending). ``pts (n, k, 2)``: each echo's ``k`` points,
    an echo scoring the best of them; with ``use_near``, each point's score less
    ``near_field``'s at its twin in ``near (n, k, 2)``."""
    n, m = pts.shape[0], pts.shape[1]
    inv = 1.0 / cs
    best, bx, by, bth = -math.inf, 0.0, 0.0, 0.0
    prior = math.nan
    gx = np.empty((n, m))
    gy = np.empty((n, m))
    hx = np.empty((n, m))
    hy = np.empty((n, m))
    for t in range(dths.shape[0]):
        th = pth + dths[t]
        c, s = math.cos(th), math.sin(th)
        for k in range(n):  # the points turned, in fractional cells from the grid's origin
            for q in range(m):
                gx[k, q] = (c * pts[k, q, 0] - s * pts[k, q, 1] - x_min) * inv - 0.5
                gy[k, q] = (s * pts[k, q, 0] + c * pts[k, q, 1] - y_min) * inv - 0.5
                if use_near:
                    hx[k, q] = (c * near[k, q, 0] - s * near[k, q, 1] - x_min) * inv - 0.5
                    hy[k, q] = (s * near[k, q, 0] + c * near[k, q, 1] - y_min) * inv - 0.5
        for a in range(dxs.shape[0]):
            ox = (px + dxs[a]) * inv
            for b in range(dxs.shape[0]):
                oy = (py + dxs[b]) * inv
                acc = 0.0
                for k in range(n):
                    v = -math.inf
                    for q in range(m):
                        e = _sample(field, gx[k, q] + ox, gy[k, q] + oy)
                        if use_near:
                            e -= _sample(near_field, hx[k, q] + ox, hy[k, q] + oy)
                        v = max(v, e)
                    acc += v
                pen = weight * ((dxs[a] ** 2 + dxs[b] ** 2) / (win_xy * win_xy)
                                + dths[t] ** 2 / (win_th * win_th))
                v = acc / n - pen
                if dths[t] == 0.0 and dxs[a] == 0.0 and dxs[b] == 0.0:
                    prior = v
                if v > best:
                    best, bx, by, bth = v, dxs[a], dxs[b], dths[t]
    return best, bx, by, bth, prior


def match_scan(*, field: np.ndarray, x_min_m: float, y_min_m: float, cell_size_m: float,
               points_xy: np.ndarray, prior_pose: tuple[float, float, float],
               params: MatchParams, near_xy: np.ndarray | None = None,
               near_field: np.ndarray | None = None
               ) -> tuple[tuple[float, float, float], float, float]:
    """The pose (x m, y m, heading rad) within the search window round ``prior_pose`` under
    which the echo points ``points_xy (k, 2)`` (metres, in the robot's frame) best fit the
    ``field (ny, nx)`` (:func:`score_field` of a grid with that origin and cell), its score,
    and the prior's score (scores: the mean field value under the points less the prior
    penalty). ``near_xy`` (the points' shape), with ``near_field`` (the field's shape): each
    point's value less ``near_field``'s at its twin there. With no points, the prior and NaN
    scores."""
    pts = np.asarray(points_xy, dtype=np.float64)
    pts = np.ascontiguousarray(pts.reshape(len(pts), -1, 2) if pts.ndim == 3 else
                               pts.reshape(-1, 1, 2))
    use_near = near_xy is not None
    near = np.ascontiguousarray(np.asarray(near_xy, dtype=np.float64).reshape(pts.shape)
                                if use_near else pts)
    nf = np.ascontiguousarray(near_field if use_near else field, dtype=np.float64)
    x, y, th = (float(v) for v in prior_pose)
    if len(pts) == 0:
        return (x, y, th), math.nan, math.nan
    f = np.ascontiguousarray(field, dtype=np.float64)
    dxs = _lattice(params.window_xy_m, params.step_xy_m)
    dths = _lattice(params.window_th_rad, params.step_th_rad)
    best, bx, by, bth, prior = _search(f, float(x_min_m), float(y_min_m), float(cell_size_m),
                                       pts, x, y, th, dxs, dths, params.window_xy_m,
                                       params.window_th_rad, params.prior_weight, near, nf,
                                       use_near)
    return (x + bx, y + by, th + bth), float(best), float(prior)


def match_scan_numpy(*, field: np.ndarray, x_min_m: float, y_min_m: float, cell_size_m: float,
                     points_xy: np.ndarray, prior_pose: tuple[float, float, float],
                     params: MatchParams, near_xy: np.ndarray | None = None,
                     near_field: np.ndarray | None = None
                     ) -> tuple[tuple[float, float, float], float, float]:
    """The numpy twin of :func:`match_scan`: every pose of the lattice scored at once."""
    pts = np.asarray(points_xy, dtype=np.float64)
    pts = pts if pts.ndim == 3 else pts.reshape(-1, 1, 2)
    x, y, th = (float(v) for v in prior_pose)
    if len(pts) == 0:
        return (x, y, th), math.nan, math.nan
    dxs = _lattice(params.window_xy_m, params.step_xy_m)
    dths = _lattice(params.window_th_rad, params.step_th_rad)
    T, A, B = np.meshgrid(dths, dxs, dxs, indexing="ij")  # the kernel's lattice order

    def sampled(f: np.ndarray, p: np.ndarray) -> np.ndarray:
        ny, nx = f.shape
        c, s = np.cos(th + T)[..., None, None], np.sin(th + T)[..., None, None]
        wx = c * p[..., 0] - s * p[..., 1] + (x + A)[..., None, None]
        wy = s * p[..., 0] + c * p[..., 1] + (y + B)[..., None, None]
        fx = (wx - x_min_m) / cell_size_m - 0.5
        fy = (wy - y_min_m) / cell_size_m - 0.5
        j0, i0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
        ok = (j0 >= 0) & (i0 >= 0) & (j0 + 1 < nx) & (i0 + 1 < ny)
        j0c, i0c = np.clip(j0, 0, nx - 2), np.clip(i0, 0, ny - 2)
        tx, ty = fx - j0, fy - i0
        v = ((f[i0c, j0c] * (1 - tx) + f[i0c, j0c + 1] * tx) * (1 - ty)
             + (f[i0c + 1, j0c] * (1 - tx) + f[i0c + 1, j0c + 1] * tx) * ty)
        return np.where(ok, v, 0.5)

    v = sampled(np.asarray(field, dtype=np.float64), pts)
    if near_xy is not None:
        v = v - sampled(np.asarray(near_field, dtype=np.float64),
                        np.asarray(near_xy, dtype=np.float64).reshape(pts.shape))
    score = v.max(axis=-1).mean(axis=-1)
    score -= params.prior_weight * ((A ** 2 + B ** 2) / params.window_xy_m ** 2
                                    + T ** 2 / params.window_th_rad ** 2)
    k = int(np.argmax(score))
    t, a, b = np.unravel_index(k, score.shape)
    prior = score[len(dths) // 2, len(dxs) // 2, len(dxs) // 2]
    return ((x + dxs[a], y + dxs[b], th + dths[t]), float(score.flat[k]), float(prior))


def compose(a: tuple[float, float, float], b: tuple[float, float, float]
            ) -> tuple[float, float, float]:
    """The pose ``b`` (in ``a``'s frame) in the world: ``a ⊕ b``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def relative(a: tuple[float, float, float], b: tuple[float, float, float]
             ) -> tuple[float, float, float]:
    """The pose ``b`` in ``a``'s frame: ``a⁻¹ ⊕ b``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return (c * dx + s * dy, -s * dx + c * dy, b[2] - a[2])


class SonarCorrector:
    """The scan-to-map correction of a run. It keeps a map of its own, an evidence grid like the
    robot's (``map_grid``, empty, the same extent, cell, rule and model), into which each
    reading is fused only once it has been matched: readings are queued as they come
    (:meth:`push`) and, every ``params.every_steps`` of them, the queued echoes are matched
    against the map of the readings before them (:meth:`correct`), then fused at the corrected
    poses. Why a map of its own: the robot's grid has fused the queued readings already, at the
    uncorrected poses, and matching them against themselves would hold every estimate where it
    is (Hector and Karto match a scan before they add it to the map, for the same reason).
    With ``learn=False`` the map is held as given (a map made beforehand: nothing is fused)."""

    def __init__(self, map_grid, params: MatchParams | None = None, *,
                 divergence_rad: float = math.radians(15.0), arc_points: int = 5,
                 learn: bool = True) -> None:
        self.params = params or MatchParams()
        self.map = map_grid
        self.learn = learn
        #: Where across a beam (rad off its axis) an echo's points are put.
        self.arc_offsets_rad = np.linspace(-0.5, 0.5, arc_points) * divergence_rad
        self._queue: list[tuple[np.ndarray, np.ndarray]] = []
        self.readings = 0
        #: Corrections tried and applied (a changed pose) so far.
        self.tries = 0
        self.applied = 0
        self.last_score = math.nan
        self.last_prior_score = math.nan
        # The held masses (params.hold_below_unknown) and which cells hold them.
        self._held = np.zeros(map_grid.masses.shape) if self.params.hold_below_unknown else None
        self._is_held = np.zeros(map_grid.shape, dtype=bool)

    def push(self, sonar_poses: np.ndarray, ranges_m: np.ndarray) -> None:
        """Queue one reading: ``sonar_poses (n, 3)`` world poses under the estimate,
        ``ranges_m (n,)`` (inf: no echo)."""
        self._queue.append((np.array(sonar_poses, dtype=np.float64).reshape(-1, 3),
                            np.array(ranges_m, dtype=np.float64).reshape(-1)))
        self.readings += 1

    def due(self) -> bool:
        """Whether a correction is due after the last :meth:`push`."""
        return len(self._queue) >= self.params.every_steps

    def correct(self, pose: tuple[float, float, float]) -> tuple[float, float, float]:
        """The estimate ``pose`` corrected by matching the queued readings against the map,
        which then fuses them at their corrected poses; ``pose`` itself when there are too few
        echoes or nothing better than the prior."""
        g = self.map
        sp = np.concatenate([p[np.isfinite(r)] for p, r in self._queue]) if self._queue \
            else np.zeros((0, 3))
        rr = np.concatenate([r[np.isfinite(r)] for _, r in self._queue]) if self._queue \
            else np.zeros(0)
        # Each echo as points across its beam at its range: the sonar reports the nearest
        # surface within its cone, seldom the one on its axis.
        a = sp[:, 2:3] + self.arc_offsets_rad[None, :]
        world = np.stack([sp[:, 0:1] + rr[:, None] * np.cos(a),
                          sp[:, 1:2] + rr[:, None] * np.sin(a)], axis=-1)
        new = tuple(pose)
        if len(world) >= self.params.min_points and g.updates > 0:
            self.tries += 1
            c, s = math.cos(pose[2]), math.sin(pose[2])

            def to_local(pts: np.ndarray) -> np.ndarray:
                dx, dy = pts[..., 0] - pose[0], pts[..., 1] - pose[1]
                return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)

            near = None
            if self.params.edge_m > 0.0:
                rn = np.maximum(rr - self.params.edge_m, 0.0)[:, None]
                near = to_local(np.stack([sp[:, 0:1] + rn * np.cos(a),
                                          sp[:, 1:2] + rn * np.sin(a)], axis=-1))
            field, near_field, x0, y0 = self._field(world.reshape(-1, 2))
            new, best, prior = match_scan(field=field, x_min_m=x0, y_min_m=y0,
                                          cell_size_m=g.cell_size_m, points_xy=to_local(world),
                                          prior_pose=pose, params=self.params, near_xy=near,
                                          near_field=near_field)
            if self.params.gain != 1.0 and new != tuple(pose):
                k = self.params.gain
                new = tuple(p + k * (q - p) for p, q in zip(pose, new, strict=True))
            self.last_score, self.last_prior_score = best, prior
            self.applied += new != tuple(pose)
        for p, r in self._queue if self.learn else ():  # fused at the corrected poses
            g.update(moved(p, pose, new), r)
        if self._held is not None and self.learn and len(sp):
            self._hold(sp)
        self._queue.clear()
        return new

    def _hold(self, sonar_poses: np.ndarray) -> None:
        """Hold the masses of the cells the readings from ``sonar_poses`` may have reached
        whose unknown mass fell below ``params.hold_below_unknown`` for the first time."""
        g = self.map
        i0, i1, j0, j1 = self._box(sonar_poses[:, :2], g.model.max_range_m + g.cell_size_m)
        m = g.masses[i0:i1, j0:j1]
        new = (m[..., 2] < self.params.hold_below_unknown) & ~self._is_held[i0:i1, j0:j1]
        self._held[i0:i1, j0:j1][new] = m[new]
        self._is_held[i0:i1, j0:j1] |= new

    def _box(self, xy: np.ndarray, reach: float) -> tuple[int, int, int, int]:
        """The rows and columns ``[i0, i1) x [j0, j1)`` of the map's cells within ``reach``
        (m) of the points' bounding box."""
        g = self.map
        cs = g.cell_size_m
        ny, nx = g.shape
        j0 = max(0, int((xy[:, 0].min() - reach - g.x_min_m) // cs))
        j1 = min(nx, int((xy[:, 0].max() + reach - g.x_min_m) // cs) + 1)
        i0 = max(0, int((xy[:, 1].min() - reach - g.y_min_m) // cs))
        i1 = min(ny, int((xy[:, 1].max() + reach - g.y_min_m) // cs) + 1)
        return i0, i1, j0, j1

    def _field(self, world: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        """The score field over the map's cells round the points (the search window and two
        cells beyond), the cells' BetP(O) (what an echo's near point is scored on), and their
        origin: the whole grid's field would cost more than the match on a large map."""
        g = self.map
        cs = g.cell_size_m
        reach = self.params.window_xy_m + 2.0 * cs + float(np.max(np.hypot(
            world[:, 0] - world[:, 0].mean(), world[:, 1] - world[:, 1].mean()))) * \
            math.sin(min(self.params.window_th_rad, math.pi / 2))
        i0, i1, j0, j1 = self._box(world, reach)
        if j1 <= j0 or i1 <= i0:
            return np.full((1, 1), 0.5), np.full((1, 1), 0.5), g.x_min_m, g.y_min_m
        m = g.masses[i0:i1, j0:j1]
        if self._held is not None:
            m = np.where(self._is_held[i0:i1, j0:j1, None], self._held[i0:i1, j0:j1], m)
        return (score_field(m), m[..., 1] + 0.5 * m[..., 2], g.x_min_m + j0 * cs,
                g.y_min_m + i0 * cs)


def corrector_map(grid, params: MatchParams):
    """An empty evidence grid over ``grid``'s extent, with its rule and inverse model, at the
    cell ``params.map_cell_m`` and the model's range error ``params.map_eps_m`` (``grid``'s
    where ``None``): the corrector's own map."""
    from dataclasses import replace

    from robosim.evidence.grid import EvidenceGrid

    ny, nx = grid.shape
    cs = grid.cell_size_m
    cell = cs if params.map_cell_m is None else params.map_cell_m
    return EvidenceGrid(width_m=nx * cs, height_m=ny * cs, x_min_m=grid.x_min_m,
                        y_min_m=grid.y_min_m, cell_size_m=cell, rule=grid.rule,
                        model=grid.model if params.map_eps_m is None
                        else replace(grid.model, eps_m=params.map_eps_m))


def moved(poses: np.ndarray, old: tuple[float, float, float],
          new: tuple[float, float, float]) -> np.ndarray:
    """World poses ``(n, 3)`` under the estimate ``old`` moved with it to ``new``: the same
    poses in the robot's frame."""
    if tuple(old) == tuple(new):
        return poses
    c, s = math.cos(old[2]), math.sin(old[2])
    dx, dy = poses[:, 0] - old[0], poses[:, 1] - old[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    nc, ns = math.cos(new[2]), math.sin(new[2])
    out = np.empty_like(poses)
    out[:, 0] = new[0] + nc * lx - ns * ly
    out[:, 1] = new[1] + ns * lx + nc * ly
    out[:, 2] = poses[:, 2] + (new[2] - old[2])
    return out


class SonarLocalization(DeadReckoning):
    """``localization: sonar``: dead reckoning (Stage's drifting odometry, from its own
    stream) corrected by a :class:`SonarCorrector`: each reading is queued under the belief
    before it is fused, and every ``match.every_steps`` readings the belief is matched against
    the corrector's map (made on the first reading, empty, like the robot's grid)."""

    def __init__(self, *, start: tuple[float, float, float], params: OdometryParams, seed: int,
                 match: MatchParams | None = None) -> None:
        super().__init__(start=start, params=params, seed=seed)
        self.match = match or MatchParams()
        self.corrector: SonarCorrector | None = None

    def correct(self, *, ranges_m: np.ndarray, sonar_local: np.ndarray,
                grid) -> tuple[float, float, float]:
        if self.corrector is None:
            self.corrector = SonarCorrector(corrector_map(grid, self.match), self.match,
                                            divergence_rad=grid.model.divergence_rad)
        local = np.asarray(sonar_local, dtype=np.float64).reshape(-1, 3)
        x, y, th = self._pose
        poses = poses_to_world(x, y, th, np.ascontiguousarray(local[:, :2]),
                               np.ascontiguousarray(local[:, 2]), np.empty((len(local), 3)))
        self.corrector.push(poses, ranges_m)
        if self.corrector.due():
            cx, cy, cth = self.corrector.correct(self._pose)
            self._pose = (cx, cy, math.remainder(cth, 2.0 * math.pi))
        return self._pose

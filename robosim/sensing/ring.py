"""The Pioneer 2 DX's 16-sonar ring as a sensor: fans of rays, noise, dropouts, specular misses.

Each sonar is modelled as a fan of ``rays_per_sonar`` rays spread evenly over its beam
(``divergence_rad`` wide, centred on the sonar's heading; with an odd count the middle ray is the
axis). Its reading is the nearest echo among its rays, then:

* noise on real echoes only, Stage's ranger model:
  ``r + r * noise_prop * U(-1, 1) + N(0, noise_std_m)``;
* a noisy value ``>= max_range_m`` is no echo (``math.inf``); nothing beyond ``max_range_m`` is
  ever sensed (rays are cast to ``max_range_m``);
* a true echo closer than ``min_range_m`` reports ``min_range_m`` (the sensor clamps: the obstacle
  is reported as close as it can be, the conservative choice), and so does a noisy value below
  ``min_range_m``: readings are never zero or negative;
* ``specular``: a ray meeting a surface at an incidence above ``specular_max_incidence_rad`` (from
  the normal) returns no echo, so the sonar reports what its other rays see, or nothing;
* ``specular_bounce`` (with ``specular``): a specular ray is not lost but mirrored; the second
  surface it meets within the specular angle returns a long echo, ``d1 + d2``
  (:func:`robosim.sensing.failures.reflect_ranges`);
* ``dropout_prob``: the reading is lost (``math.inf``);
* ``crosstalk_prob``: the reading hears a neighbour's pulse instead
  (:func:`robosim.sensing.failures.crosstalk`; two uniforms more per sonar, drawn only when
  ``crosstalk_prob > 0``).

The ring owns nothing but its parameters and precomputed geometry; all randomness comes from the
generator passed to :meth:`SonarRing.read`, which draws a fixed number of variates per call
(``3 * n_sonars``: uniforms, normals, dropout uniforms) whatever the sonars see, so a run is
bit-for-bit reproducible from its seed and streams never drift between worlds.

Units: metres, radians (sonar poses are given as in :data:`robosim.pioneer.SONAR_POSES`:
``(x m, y m, heading deg)`` in the robot frame).
"""

from __future__ import annotations

import math

import numpy as np

from robosim import pioneer
from robosim._jit import njit
from robosim.geometry import (
    CapsuleIndex,
    Capsules,
    RayHits,
    cast_among,
    poses_to_world,
    ray_cast,
    to_world,
)
from robosim.sensing.base import RingParams
from robosim.sensing.failures import crosstalk, reflect_ranges, reflect_ranges_numpy

#: Up to this many capsules, :meth:`SonarRing.sense` casts its fans over the capsules within
#: range (``geometry.cast_fans``) instead of through the bucket index. Timed on the paper's
#: scenes (5-23 capsules: the fans 1.3-1.9x faster) and on perf/bench_sim.py's room with 10-50
#: walls (faster up to 30, slower from 40 on: at 50 the index is 1.4x faster).
FANS_MAX_CAPSULES = 32


def fan_offsets_rad(divergence_rad: float, rays: int) -> np.ndarray:
    """Angular offsets ``(rays,)`` of a fan's rays from the sonar axis, radians: evenly spaced from
    ``-divergence/2`` to ``+divergence/2`` (just the axis for a single ray)."""
    if rays == 1:
        return np.zeros(1)
    return np.linspace(-0.5 * divergence_rad, 0.5 * divergence_rad, rays)


class SonarRing:
    """The sonar ring of one robot in one world (fixed capsules).

    ``sonar_poses (k, 3)``: ``(x m, y m, heading deg)`` per sonar in the robot frame (x forward,
    y left), default the Pioneer 2 DX's 16. The capsule index is built once here (or pass one
    built from the same ``caps``). ``fans``: whether :meth:`sense` casts each sonar's fan over
    the capsules within range rather than through the index (the same hits; default: up to
    :data:`FANS_MAX_CAPSULES` capsules, where it is the faster). :meth:`sense` fills buffers of
    the ring's own: one ring is not for several threads at once.
    """

    def __init__(
        self,
        caps: Capsules,
        params: RingParams,
        *,
        sonar_poses: np.ndarray = pioneer.SONAR_POSES,
        index: CapsuleIndex | None = None,
        fans: bool | None = None,
    ) -> None:
        poses = np.array(sonar_poses, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(poses)):
            raise ValueError("SonarRing: sonar poses must be finite")
        self.caps = caps
        self.params = params
        if index is not None and index.n_capsules != len(caps):
            raise ValueError("SonarRing: the index was built for other capsules")
        self._index = index
        self.n_sonars = len(poses)
        k = params.rays_per_sonar
        self._xy = poses[:, :2].copy()  # (n, 2) robot frame, metres
        self._heading = np.deg2rad(poses[:, 2])  # (n,) robot frame, radians
        #: Robot-frame ray origins (n*k, 2) and ray angles (n*k,), sonar-major.
        self._ray_xy = np.repeat(self._xy, k, axis=0)
        self._ray_angle = np.repeat(self._heading, k) + np.tile(
            fan_offsets_rad(params.divergence_rad, k), self.n_sonars
        )
        self._cos_specular = math.cos(params.specular_max_incidence_rad)
        for arr in (self._xy, self._heading, self._ray_xy, self._ray_angle):
            arr.setflags(write=False)
        self._fans = len(caps) <= FANS_MAX_CAPSULES if fans is None else bool(fans)
        # What the kernel of sense takes, packed once (each argument of a compiled call costs
        # ~0.1 us; 31 of them cost more than the ring's noise model): the sonars' and the
        # rays' robot-frame poses as (x, y, heading) rows, and the scalars.
        self._local = np.column_stack([self._xy, self._heading])
        self._rays = np.column_stack([self._ray_xy, self._ray_angle])
        # The fans need no index: it is built when first asked for, and its fields here are
        # unused (0) with the fans.
        grid: tuple[float, ...] = (0.0,) * 5
        if not self._fans:
            ix = self.index
            grid = (ix.x0_m, ix.y0_m, ix.bucket_m, ix.nx, ix.ny)
        self._par = np.array([k, params.max_range_m, self._fans, *grid, params.specular,
                              self._cos_specular, params.dropout_prob, params.noise_prop,
                              params.noise_std_m, params.min_range_m], dtype=np.float64)
        for arr in (self._local, self._rays, self._par):
            arr.setflags(write=False)
        # The draws of one reading (sense), filled in place: numpy's allocation and the
        # broadcasting of uniform(-1, 1, n) cost more than the draws (each overwritten before
        # it is read, so a reused buffer changes nothing). Rows as views made once.
        self._draws = np.empty((3, self.n_sonars))
        self._draw_rows = tuple(self._draws)
        self._cross = np.empty((2, self.n_sonars)) if params.crosstalk_prob > 0.0 else None
        self._bounce = params.specular and params.specular_bounce

    @property
    def index(self) -> CapsuleIndex:
        """The bucket index of :attr:`caps`: the one given, else built on first use (the fans
        never use it)."""
        if self._index is None:
            self._index = CapsuleIndex.build(self.caps)
        return self._index

    @property
    def local(self) -> np.ndarray:
        """The sonars' robot-frame poses ``(n, 3)``: x m, y m, heading rad (read only)."""
        return self._local

    @property
    def fans(self) -> bool:
        """Whether :meth:`sense` casts the fans over the capsules within range
        (``geometry.cast_fans``) rather than through the index: the same hits; on a world of
        few capsules the index's buckets cost more than the capsules they skip."""
        return self._fans

    def world_poses(self, x_m: float, y_m: float, heading_rad: float) -> np.ndarray:
        """World poses ``(n, 3)`` of the sonars, ``(x m, y m, heading rad)``, for a robot pose."""
        return poses_to_world(float(x_m), float(y_m), float(heading_rad), self._xy,
                              self._heading, np.empty((self.n_sonars, 3)))

    def cast(self, x_m: float, y_m: float, heading_rad: float, *,
             dynamic: Capsules | None = None) -> RayHits:
        """The noise-free hits of all ``n * rays_per_sonar`` rays (sonar-major) for a robot pose,
        cast to ``max_range_m`` (``dynamic``: as :meth:`sense` takes it; a hit's ``capsule``
        then counts the dynamic capsules after the ring's own)."""
        rays = poses_to_world(float(x_m), float(y_m), float(heading_rad), self._ray_xy,
                              self._ray_angle, np.empty((len(self._ray_xy), 3)))
        if dynamic is not None and len(dynamic):
            return ray_cast(Capsules.concat([self.caps, dynamic]), rays[:, :2], rays[:, 2],
                            max_range_m=self.params.max_range_m)
        return ray_cast(
            self.caps,
            rays[:, :2],
            rays[:, 2],
            max_range_m=self.params.max_range_m,
            index=self.index,
        )

    def true_ranges(self, x_m: float, y_m: float, heading_rad: float, *,
                    dynamic: Capsules | None = None) -> np.ndarray:
        """Noise-free ranges ``(n,)``, metres (``inf``: no echo): the nearest echo in each fan,
        specular rays rejected if enabled; no clamping to the minimum range (``dynamic``: as
        :meth:`sense` takes it)."""
        hits = self.cast(x_m, y_m, heading_rad, dynamic=dynamic)
        d = hits.dist_m
        if self.params.specular:
            # nan (no hit) compares False: those rays are inf already.
            spec = hits.cos_incidence < self._cos_specular
            long = math.inf
            if self._bounce:
                rays = poses_to_world(float(x_m), float(y_m), float(heading_rad), self._ray_xy,
                                      self._ray_angle, np.empty((len(self._ray_xy), 3)))
                long = reflect_ranges_numpy(rays[:, :2], rays[:, 2], d, hits.cos_incidence,
                                            self.caps.a, self.caps.b, self.caps.radius,
                                            self.params.max_range_m, self._cos_specular)
            d = np.where(spec, long, d)
        return d.reshape(self.n_sonars, self.params.rays_per_sonar).min(axis=1)

    def read(
        self, x_m: float, y_m: float, heading_rad: float, rng: np.random.Generator
    ) -> np.ndarray:
        """One reading of every sonar for a robot pose: ``(n,)`` float64 ranges in metres,
        ``math.inf`` for no echo. Draws exactly ``3 * n`` variates from ``rng``."""
        return self.sense(x_m, y_m, heading_rad, rng)[1]

    def sense(
        self, x_m: float, y_m: float, heading_rad: float, rng: np.random.Generator, *,
        dynamic: Capsules | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The sonars' world poses ``(n, 3)`` (as :meth:`world_poses`) and one reading of every
        sonar (as :meth:`read`), in one compiled pass: cast, nearest echo per fan, noise.
        ``dynamic``: capsules that hold only for this reading (the movers' and other robots'
        shapes now), cast beside the ring's own; ``None`` casts the ring's alone."""
        if not (math.isfinite(x_m) and math.isfinite(y_m) and math.isfinite(heading_rad)):
            raise ValueError("SonarRing: the robot pose must be finite")
        n = self.n_sonars
        # Fixed draws, whatever the hits and parameters: uniforms on [0, 1) that the kernel
        # maps to [-1, 1) as rng.uniform(-1.0, 1.0, n) does (low + (high - low) * u, the same
        # stream and the same values), normals, and the dropout uniforms (a reading is lost
        # where drop < dropout_prob).
        u01, g, drop = self._draw_rows
        rng.random(out=u01)
        rng.standard_normal(out=g)
        rng.random(out=drop)
        caps = self.caps
        poses = np.empty((n, 3))
        ranges = np.empty(n)
        # No index for the fans: None, so that the kernel compiled for them holds no index caster.
        starts, items = (None, None) if self._fans else (self.index.starts, self.index.items)
        # None when there is nothing dynamic: the kernel compiled for it holds no second cast.
        dyn = None if dynamic is None or len(dynamic.radius) == 0 else (dynamic.a, dynamic.b,
                                                                        dynamic.radius)
        # None unless bouncing: the kernel compiled without it holds no reflection.
        bounce = (caps.a, caps.b, caps.radius) if self._bounce else None
        _sense(float(x_m), float(y_m), float(heading_rad), self._local, self._rays, caps.a,
               caps.b, caps.radius, starts, items, self._par, self._draws, poses, ranges, dyn,
               bounce)
        if self._cross is not None:  # two more uniforms per sonar, after the three above
            rng.random(out=self._cross[0])
            rng.random(out=self._cross[1])
            heard = np.empty(n)
            crosstalk(poses, ranges, self._cross[0], self._cross[1], self.params.crosstalk_prob,
                      self.params.min_range_m, heard)
            ranges = heard
        return poses, ranges


@njit(cache=True)
def _sense(x, y, th, local, rays, a, b, rad, starts, items, par, draws, poses, ranges, dyn,
           bounce):
    """The compiled body of :meth:`SonarRing.sense`: the same arithmetic, in the same order, as
    :meth:`SonarRing.world_poses` and :meth:`SonarRing.true_ranges` then the noise model of
    the module's docstring, written into ``poses (n, 3)`` and ``ranges (n,)``. ``local (n, 3)``
    and ``rays (n k, 3)``: the sonars' and the rays' robot-frame (x, y, heading); ``par``: the
    scalars as ``SonarRing`` packs them; ``draws (3, n)``: uniforms on [0, 1) (mapped to
    [-1, 1) as numpy's ``uniform(-1.0, 1.0)`` maps them), normals, dropout uniforms. The rays
    are cast by ``cast_fans`` when ``starts`` and ``items`` are None, else through the index
    (the same hits). None is a type to numba: the branch not taken is pruned before typing, so
    the fans' variant compiles no index caster. ``dyn``: None, or the ``(a, b, radius)`` of
    capsules cast beside the others, the nearer hit of the two kept per ray (a tie keeps the
    static hit): with the fans, in the same cast after the static ones. ``bounce``: None, or
    the ``(a, b, radius)`` of the walls that mirror a specular ray (``reflect_ranges``): its
    long echo replaces the lost one."""
    k = int(par[0])
    max_range = par[1]
    x0, y0, h = par[3], par[4], par[5]
    nx, ny = int(par[6]), int(par[7])
    specular = par[8] != 0.0
    cos_specular, dropout_prob, noise_prop, noise_std, min_range = (par[9], par[10], par[11],
                                                                    par[12], par[13])
    c, s = math.cos(th), math.sin(th)
    n = local.shape[0]
    for i in range(n):
        poses[i, 0], poses[i, 1] = to_world(x, y, c, s, local[i, 0], local[i, 1])
        poses[i, 2] = th + local[i, 2]
    m = rays.shape[0]
    origins = np.empty((m, 2))
    angles = np.empty(m)
    for i in range(m):
        origins[i, 0], origins[i, 1] = to_world(x, y, c, s, rays[i, 0], rays[i, 1])
        angles[i] = th + rays[i, 2]
    if dyn is not None and starts is None:
        # The fans cast once over the walls then the dynamic capsules: the hits of a cast over
        # each kept nearer per ray (the same capsules tested alike, ties to the walls' first),
        # without a second pass over the rays.
        ja, jb, jr = _joined(a, b, rad, dyn[0], dyn[1], dyn[2])
        d, cos_inc = cast_among(origins, angles, k, ja, jb, jr, max_range, x0, y0, h, nx, ny,
                                starts, items, None)
    else:
        d, cos_inc = cast_among(origins, angles, k, a, b, rad, max_range, x0, y0, h, nx, ny,
                                starts, items, dyn)
    long = d  # read only where bounce is given (a branch pruned at compile time otherwise)
    if bounce is not None:
        long = np.empty(m)
        reflect_ranges(origins, angles, d, cos_inc, bounce[0], bounce[1], bounce[2], max_range,
                       cos_specular, long)
    for i in range(n):
        true = math.inf
        for j in range(i * k, (i + 1) * k):
            dj = d[j]
            if specular and cos_inc[j] < cos_specular:  # NaN (no hit) compares False
                dj = math.inf if bounce is None else long[j]
            true = min(true, dj)
        echo = true < math.inf
        t = true if echo else 0.0
        u = -1.0 + 2.0 * draws[0, i]  # numpy's uniform(-1.0, 1.0): low + (high - low) * u
        noisy = t + t * noise_prop * u + noise_std * draws[1, i]
        r = max(noisy, min_range)
        if noisy >= max_range:
            r = math.inf
        if t < min_range:  # true echoes closer than the minimum range
            r = min_range
        if not echo or draws[2, i] < dropout_prob:
            r = math.inf
        ranges[i] = r


@njit(cache=True)
def _joined(a, b, rad, da, db, drad):
    """The capsules ``a, b, rad`` then ``da, db, drad``, in new arrays (``numpy.concatenate``
    of each pair, in a compiled caller)."""
    n0, n1 = rad.shape[0], drad.shape[0]
    ja = np.empty((n0 + n1, 2))
    jb = np.empty((n0 + n1, 2))
    jr = np.empty(n0 + n1)
    ja[:n0] = a
    jb[:n0] = b
    jr[:n0] = rad
    ja[n0:] = da
    jb[n0:] = db
    jr[n0:] = drad
    return ja, jb, jr

"""A planar scanning laser (Stage's ``sicklaser``: 180 degrees, 180 samples, 8 m) as a sensor.

The laser sits at ``pose`` on the robot (x m forward, y m left, heading rad). Its ``samples``
beams are spread evenly over ``fov_rad`` centred on its heading (the first at ``-fov / 2``, the
last at ``+fov / 2``; a single beam along the heading), each a single ray (a laser's spot is far
below a grid cell), cast to ``range_max_m``. A beam's reading is its ray's first hit plus
``N(0, noise_std_m)``; no hit, or a noisy value at or beyond ``range_max_m``, is no return
(``math.inf``); a noisy value below :data:`LASER_MIN_RANGE_M` reads that (readings are never
zero or negative). Stage's ranger model adds no noise by default, and neither does this one.

Randomness: :meth:`Laser.sense` draws exactly ``samples`` standard normals from the generator
it is given, whatever the beams see, so a run with a laser stays reproducible from its seed and
draws nothing for the laser when it has none.

The rays are cast by ``geometry.cast_fans`` (all beams share the origin, so they are one fan:
the capsules beyond range are dropped once for every beam), or through the world's bucket index
(``geometry.cast_indexed``) on worlds of many capsules; the same hits either way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robosim._jit import njit
from robosim.geometry import CapsuleIndex, Capsules, cast_among, to_world
from robosim.sensing.ring import FANS_MAX_CAPSULES

#: The smallest range a beam reports, metres: a noisy value below it reads this.
LASER_MIN_RANGE_M = 0.001

#: Up to this many capsules the laser casts its one fan over the capsules within range rather
#: than through the bucket index: the ring's threshold, which fits the laser too
#: (``python -m perf.bench_laser`` times both: in a 10 m room the fan is 1.09x the index's
#: speed at 50 capsules, 0.06x at 256; an 8 m laser drops few capsules as out of range).
LASER_FANS_MAX_CAPSULES = FANS_MAX_CAPSULES


@dataclass(frozen=True)
class LaserParams:
    """Parameters of the laser (metres, radians); the defaults are Stage's ``sicklaser``
    (``sick.inc``: ``range [0.0 8.0]``, ``fov 180``, ``samples 180``, no noise), mounted at the
    robot's centre facing forward as Stage's Pioneer worlds mount it."""

    #: The scan's full angle, radians.
    fov_rad: float = math.pi
    #: Beams per scan, spread evenly over the field of view, its two edges included.
    samples: int = 180
    #: The farthest range sensed, metres; farther hits are no return.
    range_max_m: float = 8.0
    #: Standard deviation of the Gaussian range noise, metres.
    noise_std_m: float = 0.0
    #: Where the laser sits on the robot: (x m forward, y m left, heading rad).
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        def bad(msg: str) -> None:
            raise ValueError(f"LaserParams: {msg}")

        if not (math.isfinite(self.fov_rad) and 0.0 < self.fov_rad <= 2.0 * math.pi):
            bad(f"fov_rad must lie in (0, 2 pi], got {self.fov_rad!r}")
        if isinstance(self.samples, bool) or int(self.samples) != self.samples \
                or self.samples < 1:
            bad(f"samples must be an integer >= 1, got {self.samples!r}")
        if not (math.isfinite(self.range_max_m) and self.range_max_m > LASER_MIN_RANGE_M):
            bad(f"range_max_m must be finite and > {LASER_MIN_RANGE_M}, got "
                f"{self.range_max_m!r}")
        if not (math.isfinite(self.noise_std_m) and self.noise_std_m >= 0.0):
            bad(f"noise_std_m must be finite and >= 0, got {self.noise_std_m!r}")
        if len(self.pose) != 3 or not all(math.isfinite(v) for v in self.pose):
            bad(f"pose must be three finite numbers, got {self.pose!r}")


def beam_angles_rad(*, fov_rad: float, samples: int) -> np.ndarray:
    """The beams' angles from the laser's heading, ``(samples,)`` radians: evenly spaced from
    ``-fov / 2`` to ``+fov / 2`` (for a full circle, ``2 pi / samples`` apart so that no two
    beams coincide); a single beam along the heading."""
    if samples == 1:
        return np.zeros(1)
    if fov_rad >= 2.0 * math.pi:
        return -math.pi + np.arange(samples) * (2.0 * math.pi / samples)
    return np.linspace(-0.5 * fov_rad, 0.5 * fov_rad, samples)


class Laser:
    """The laser of one robot in one world (fixed capsules). ``index``: the world's bucket
    index, if built already. :meth:`sense` fills buffers of its own: not for several threads."""

    def __init__(self, caps: Capsules, params: LaserParams, *,
                 index: CapsuleIndex | None = None, fans: bool | None = None) -> None:
        self.caps = caps
        self.params = params
        if index is not None and index.n_capsules != len(caps):
            raise ValueError("Laser: the index was built for other capsules")
        self._index = index
        self.n_beams = int(params.samples)
        self.angles_rad = beam_angles_rad(fov_rad=params.fov_rad, samples=self.n_beams)
        self.angles_rad.setflags(write=False)
        self._fans = len(caps) <= LASER_FANS_MAX_CAPSULES if fans is None else bool(fans)
        grid: tuple[float, ...] = (0.0,) * 5
        if not self._fans:
            ix = self.index
            grid = (ix.x0_m, ix.y0_m, ix.bucket_m, ix.nx, ix.ny)
        lx, ly, lth = (float(v) for v in params.pose)
        self._par = np.array([lx, ly, lth, params.range_max_m, params.noise_std_m,
                              LASER_MIN_RANGE_M, *grid], dtype=np.float64)
        self._par.setflags(write=False)
        self._draws = np.empty(self.n_beams)
        self._origins = np.empty((self.n_beams, 2))
        self._angles = np.empty(self.n_beams)

    @property
    def index(self) -> CapsuleIndex:
        """The bucket index of :attr:`caps`, built on first use (the fan never uses it)."""
        if self._index is None:
            self._index = CapsuleIndex.build(self.caps)
        return self._index

    @property
    def fans(self) -> bool:
        """Whether :meth:`sense` casts one fan over the capsules within range rather than
        through the index (the same hits)."""
        return self._fans

    def world_pose(self, x_m: float, y_m: float, heading_rad: float) -> tuple[float, float, float]:
        """The laser's world pose (x m, y m, heading rad) for a robot pose."""
        lx, ly, lth = self.params.pose
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        return (x_m + c * lx - s * ly, y_m + s * lx + c * ly, heading_rad + lth)

    def sense(self, x_m: float, y_m: float, heading_rad: float, rng: np.random.Generator, *,
              dynamic: Capsules | None = None) -> tuple[tuple[float, float, float], np.ndarray]:
        """The laser's world pose (x m, y m, heading rad) and one scan, ``(samples,)`` ranges
        in metres along :attr:`angles_rad` (``math.inf``: no return), in one compiled pass.
        ``dynamic``: capsules that hold only for this scan (movers, other robots), cast beside
        the world's. Draws exactly ``samples`` normals from ``rng``."""
        if not (math.isfinite(x_m) and math.isfinite(y_m) and math.isfinite(heading_rad)):
            raise ValueError("Laser: the robot pose must be finite")
        rng.standard_normal(out=self._draws)
        caps = self.caps
        starts, items = (None, None) if self._fans else (self.index.starts, self.index.items)
        dyn = None if dynamic is None or len(dynamic) == 0 else (dynamic.a, dynamic.b,
                                                                 dynamic.radius)
        ranges = np.empty(self.n_beams)
        pose = np.empty(3)
        _scan(float(x_m), float(y_m), float(heading_rad), self.angles_rad, caps.a, caps.b,
              caps.radius, starts, items, self._par, self._draws, self._origins, self._angles,
              pose, ranges, dyn)
        return (float(pose[0]), float(pose[1]), float(pose[2])), ranges


@njit(cache=True)
def _scan(x, y, th, rel, a, b, rad, starts, items, par, draws, origins, angles, pose, ranges,
          dyn):
    """The compiled body of :meth:`Laser.sense`: the laser's world pose into ``pose (3,)``,
    its beams cast from it (one fan by ``cast_fans`` when ``starts`` is None, else through the
    index) beside the ``dyn`` capsules (None: none; the nearer hit kept, a tie the static
    one), the noise of the module's docstring, the ranges into ``ranges``."""
    lx, ly, lth, max_range, noise_std, min_range = par[0], par[1], par[2], par[3], par[4], par[5]
    x0, y0, h, nx, ny = par[6], par[7], par[8], int(par[9]), int(par[10])
    c, s = math.cos(th), math.sin(th)
    ox, oy = to_world(x, y, c, s, lx, ly)
    lh = th + lth
    pose[0], pose[1], pose[2] = ox, oy, lh
    n = rel.shape[0]
    for i in range(n):
        origins[i, 0], origins[i, 1] = ox, oy
        angles[i] = lh + rel[i]
    d, _ = cast_among(origins, angles, n, a, b, rad, max_range, x0, y0, h, nx, ny, starts,
                      items, dyn)
    for i in range(n):
        t = d[i]
        if not (t < max_range):  # no hit (inf or NaN)
            ranges[i] = math.inf
            continue
        noisy = t + noise_std * draws[i]
        ranges[i] = math.inf if noisy >= max_range else max(noisy, min_range)


def scan_reference(caps: Capsules, params: LaserParams, x_m: float, y_m: float,
                   heading_rad: float, draws: np.ndarray, *,
                   dynamic: Capsules | None = None) -> np.ndarray:
    """The numpy twin of :meth:`Laser.sense`'s ranges for the normals ``draws (samples,)``:
    every beam cast by the plain ray caster (``geometry.ray_cast``, no index, no fan), the noise
    and limits of the module's docstring."""
    from robosim.geometry import ray_cast

    lx, ly, lth = params.pose
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    ox, oy = x_m + c * lx - s * ly, y_m + s * lx + c * ly
    angles = heading_rad + lth + beam_angles_rad(fov_rad=params.fov_rad, samples=params.samples)
    origins = np.tile([ox, oy], (len(angles), 1))
    allcaps = caps if dynamic is None or len(dynamic) == 0 else Capsules.concat([caps, dynamic])
    d = ray_cast(allcaps, origins, angles, max_range_m=params.range_max_m).dist_m
    d = np.where(np.isnan(d), np.inf, d)
    noisy = d + params.noise_std_m * np.asarray(draws, dtype=np.float64)
    out = np.where(noisy >= params.range_max_m, np.inf, np.maximum(noisy, LASER_MIN_RANGE_M))
    return np.where(d < params.range_max_m, out, np.inf)

"""Sonar as it fails: the long reading of a specular bounce, crosstalk between neighbouring
transducers, and the ring fired in sequence. Each is off by default; docs/sensing.md gives the
models with their sources.

* **Specular bounce** (Leonard & Durrant-Whyte, *Directed Sonar Sensing for Mobile Robot
  Navigation*, 1992, ch. 2; Kuc & Siegel 1987): a smooth wall met beyond the specular angle
  reflects the pulse away like a mirror. Where the reflected ray meets a second surface within
  the specular angle, that surface sends the echo back along the same path, and the sonar
  measures the whole path: ``d1 + d2``, a reading LONGER than the wall that is there (a
  "phantom" farther away). Where the reflected ray meets nothing within range, or meets its
  second surface beyond the specular angle too, there is no echo (more bounces lose the
  energy). :func:`reflect_ranges` casts the reflected rays; only the world's walls reflect.
* **Crosstalk** (Borenstein & Koren, "Noise rejection for ultrasonic sensors in mobile robot
  applications", ICRA 1992): a transducer hears the echo of a neighbour's pulse. With
  probability ``crosstalk_prob`` per reading, sonar ``i`` listens to the pulse of neighbour
  ``j = i - 1`` or ``i + 1`` (a uniform draw picks which), which left ``S_j`` along its axis
  and was echoed at ``H_j = S_j + r_j u_j``; sonar ``i`` measures half the path,
  ``(r_j + |H_j - S_i|) / 2``, if that echo comes before its own. :func:`crosstalk` applies it.
* **Firing in sequence** (:class:`FiringSchedule`): the transducers fire one slot apart
  (``fire_interval_s``; ActivMedia's Pioneer: 40 ms, the front and the rear array in parallel,
  so a ring of 16 is read in 320 ms), each at the robot's pose at its own firing time; a
  control step fuses only the readings taken within it.
"""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit
from robosim.geometry import Capsules, cast_fans

#: ``sonar.preset`` names to the world-file ``sonar`` keys they set (keys given beside a
#: preset win). ``pioneer``: what a Pioneer 2 DX's Polaroid ring shows; each value and its
#: source in docs/sensing.md.
PRESETS: dict[str, dict[str, float | bool | int]] = {
    "pioneer": {
        "specular": True, "specular_angle": 30.0, "specular_bounce": True,
        "crosstalk": 0.02, "fire_interval": 0.04, "fire_arrays": 2,
        "noise_prop": 0.01,
    },
}

#: Reflected rays start this far off the surface (m), so that they do not hit it again.
BOUNCE_LIFT_M = 1e-6


@njit(cache=True, error_model="numpy")
def _normal_at(px, py, ux, uy, a, b, rad):
    """The outward unit normal at the hit point ``p`` of a ray of direction ``u``: that of the
    capsule whose surface passes nearest ``p``, turned to face the ray (``n . u <= 0``)."""
    best = math.inf
    nx, ny = -ux, -uy
    for j in range(rad.shape[0]):
        dx = b[j, 0] - a[j, 0]
        dy = b[j, 1] - a[j, 1]
        l2 = dx * dx + dy * dy
        s = 0.0
        if l2 > 0.0:
            s = ((px - a[j, 0]) * dx + (py - a[j, 1]) * dy) / l2
            s = min(1.0, max(0.0, s))
        qx = px - (a[j, 0] + s * dx)
        qy = py - (a[j, 1] + s * dy)
        q = math.sqrt(qx * qx + qy * qy)
        off = abs(q - rad[j])
        if off < best and q > 0.0:
            best = off
            nx, ny = qx / q, qy / q
    if nx * ux + ny * uy > 0.0:
        nx, ny = -nx, -ny
    return nx, ny


@njit(cache=True, error_model="numpy")
def reflect_ranges(origins, angles, d, cos_inc, a, b, rad, max_range, cos_specular, out):
    """Into ``out (m,)``: for each ray ``j`` whose hit is specular (``cos_inc[j] <
    cos_specular``) the range of its bounce (``d[j] + d2`` when the mirrored ray meets a surface
    within the specular angle at ``d2``, the sum within ``max_range``), else ``inf``; ``inf``
    for the other rays too (they echo directly). ``origins (m, 2)``, ``angles (m,)``: the rays
    (world, m and rad); ``d``, ``cos_inc``: their hits (NaN cos: no hit); ``a, b, rad``: the
    walls that reflect. The mirrored rays are cast together, each a fan of one
    (``geometry.cast_fans``)."""
    m = angles.shape[0]
    ro = np.empty((m, 2))
    rang = np.empty(m)
    which = np.empty(m, dtype=np.int64)
    c = 0
    for j in range(m):
        out[j] = math.inf
        if not cos_inc[j] < cos_specular:  # NaN (no hit) and direct echoes
            continue
        ux, uy = math.cos(angles[j]), math.sin(angles[j])
        px = origins[j, 0] + d[j] * ux
        py = origins[j, 1] + d[j] * uy
        nx, ny = _normal_at(px, py, ux, uy, a, b, rad)
        dot = ux * nx + uy * ny
        ro[c, 0] = px + BOUNCE_LIFT_M * nx
        ro[c, 1] = py + BOUNCE_LIFT_M * ny
        rang[c] = math.atan2(uy - 2.0 * dot * ny, ux - 2.0 * dot * nx)
        which[c] = j
        c += 1
    if c == 0:
        return
    rd = np.empty(c)
    rcos = np.empty(c)
    cast_fans(ro[:c], rang[:c], 1, a, b, rad, max_range, rd, rcos)
    for i in range(c):
        j = which[i]
        if rd[i] <= max_range - d[j] and rcos[i] >= cos_specular:  # NaN compares False
            out[j] = d[j] + rd[i]


def reflect_ranges_numpy(origins: np.ndarray, angles: np.ndarray, d: np.ndarray,
                         cos_inc: np.ndarray, a: np.ndarray, b: np.ndarray, rad: np.ndarray,
                         max_range: float, cos_specular: float) -> np.ndarray:
    """The plain-numpy twin of :func:`reflect_ranges` (the reference its test checks it
    against), returning the ranges ``(m,)``; the capsule hits are numpy's
    :func:`robosim.geometry.ray_cast` (brute force)."""
    from robosim.geometry import Capsules, ray_cast

    caps = Capsules(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64),
                    np.asarray(rad, dtype=np.float64))
    out = np.full(len(angles), math.inf)
    spec = np.flatnonzero(np.asarray(cos_inc) < cos_specular)
    if len(spec) == 0:
        return out
    u = np.stack([np.cos(angles[spec]), np.sin(angles[spec])], axis=1)
    p = origins[spec] + d[spec, None] * u
    # the outward normal of the capsule whose surface passes nearest each hit point
    ab = b - a
    l2 = np.einsum("ij,ij->i", ab, ab)
    s = np.einsum("pij,ij->pi", p[:, None, :] - a[None], ab) / np.where(l2 > 0, l2, 1.0)
    s = np.clip(np.where(l2 > 0, s, 0.0), 0.0, 1.0)
    q = p[:, None, :] - (a[None] + s[..., None] * ab[None])
    qn = np.hypot(q[..., 0], q[..., 1])
    off = np.where(qn > 0, np.abs(qn - rad[None]), np.inf)
    k = np.argmin(off, axis=1)
    rows = np.arange(len(spec))
    n = q[rows, k] / qn[rows, k, None]
    n = np.where(np.einsum("ij,ij->i", n, u)[:, None] > 0, -n, n)
    dot = np.einsum("ij,ij->i", u, n)
    r = u - 2.0 * dot[:, None] * n
    hits = ray_cast(caps, p + BOUNCE_LIFT_M * n, np.arctan2(r[:, 1], r[:, 0]),
                    max_range_m=max_range)
    ok = (hits.dist_m <= max_range - d[spec]) & (hits.cos_incidence >= cos_specular)
    out[spec[ok]] = d[spec[ok]] + hits.dist_m[ok]
    return out


@njit(cache=True, error_model="numpy")
def crosstalk(poses, ranges, happen, which, prob, min_range, out):
    """Into ``out (n,)``: ``ranges (n,)`` with crosstalk: where ``happen[i] < prob``, sonar
    ``i`` hears neighbour ``j`` (``i - 1`` where ``which[i] < 0.5``, else ``i + 1``, round the
    ring) and reports ``(r_j + |H_j - S_i|) / 2`` when that is shorter than its own reading
    (``H_j``: the echo point on ``j``'s axis; ``inf`` readings echo nothing). ``poses (n, 3)``:
    the sonars' world poses (m, rad). Readings never fall below ``min_range``."""
    n = ranges.shape[0]
    for i in range(n):
        out[i] = ranges[i]
    for i in range(n):
        if not happen[i] < prob:
            continue
        j = (i - 1) % n if which[i] < 0.5 else (i + 1) % n
        rj = ranges[j]
        if not rj < math.inf:
            continue
        hx = poses[j, 0] + rj * math.cos(poses[j, 2])
        hy = poses[j, 1] + rj * math.sin(poses[j, 2])
        heard = 0.5 * (rj + math.hypot(hx - poses[i, 0], hy - poses[i, 1]))
        heard = max(heard, min_range)
        if heard < out[i]:
            out[i] = heard


def crosstalk_numpy(poses: np.ndarray, ranges: np.ndarray, happen: np.ndarray,
                    which: np.ndarray, prob: float, min_range: float) -> np.ndarray:
    """The plain-numpy twin of :func:`crosstalk`."""
    n = len(ranges)
    idx = np.arange(n)
    j = np.where(which < 0.5, (idx - 1) % n, (idx + 1) % n)
    rj = ranges[j]
    with np.errstate(invalid="ignore"):
        hx = poses[j, 0] + rj * np.cos(poses[j, 2])
        hy = poses[j, 1] + rj * np.sin(poses[j, 2])
        heard = np.maximum(0.5 * (rj + np.hypot(hx - poses[:, 0], hy - poses[:, 1])), min_range)
    use = (happen < prob) & np.isfinite(rj) & (heard < ranges)
    return np.where(use, heard, ranges)


class FiringSchedule:
    """Which sonars fire in each control step, and when: ``n_sonars`` split into ``arrays``
    runs of consecutive sonars that fire in parallel (the Pioneer's front 0-7 and rear 8-15),
    each array firing its sonars in order, one every ``interval_s`` seconds, from time 0."""

    def __init__(self, *, n_sonars: int, interval_s: float, arrays: int) -> None:
        if not (math.isfinite(interval_s) and interval_s > 0.0):
            raise ValueError(f"FiringSchedule: interval_s must be > 0, got {interval_s!r}")
        if not (1 <= arrays <= n_sonars):
            raise ValueError(f"FiringSchedule: arrays must be in [1, {n_sonars}], got {arrays!r}")
        self.n_sonars, self.interval_s, self.arrays = n_sonars, float(interval_s), int(arrays)
        per = -(-n_sonars // self.arrays)  # slots in a cycle
        #: The firing slot of each sonar within a cycle of ``slots`` slots.
        self.slot = np.arange(n_sonars) % per
        self.slots = per

    def firings(self, t0_s: float, t1_s: float) -> list[tuple[float, np.ndarray]]:
        """The firings in ``[t0_s, t1_s)``, in time order: ``(time s, sonar indices)``."""
        out = []
        k = math.ceil(t0_s / self.interval_s - 1e-9)
        while True:
            t = k * self.interval_s
            if t >= t1_s - 1e-12:
                break
            out.append((t, np.flatnonzero(self.slot == k % self.slots)))
            k += 1
        return out


def interpolate_pose(before: tuple[float, float, float], after: tuple[float, float, float],
                     frac: float) -> tuple[float, float, float]:
    """The pose ``frac`` (0..1) of the way from ``before`` to ``after`` (x m, y m, heading
    rad), the heading the short way round."""
    x0, y0, t0 = before
    x1, y1, t1 = after
    return (x0 + frac * (x1 - x0), y0 + frac * (y1 - y0),
            t0 + frac * math.remainder(t1 - t0, 2.0 * math.pi))


def read_in_sequence(ring, schedule: FiringSchedule, rng: np.random.Generator, *, t_s: float,
                     dt_s: float, true_before, true_after, belief_before, belief_after,
                     poses: np.ndarray, ranges: np.ndarray,
                     dynamic: Capsules | None = None) -> np.ndarray:
    """The firings of the control step that ends at ``t_s`` (those in ``[t_s - dt_s, t_s)``),
    each sensed by ``ring`` at the true pose of its time and placed at the belief of its time
    (both interpolated across the step's motion, ``*_before`` to ``*_after``), written into the
    latest ``poses (n, 3)`` and ``ranges (n,)`` in place; returns which sonars fired ``(n,)``
    bool (a sonar firing twice keeps its later reading). Each firing draws what one
    ``ring.sense`` draws: the number of firings per step depends on time alone. ``dynamic``: as
    ``ring.sense`` takes it (the movers at the step's reading)."""
    fired = np.zeros(ring.n_sonars, dtype=bool)
    t0 = t_s - dt_s
    for tau, idx in schedule.firings(t0, t_s):
        frac = min(1.0, max(0.0, (tau - t0) / dt_s))
        x, y, th = interpolate_pose(true_before, true_after, frac)
        _, r = ring.sense(x, y, th, rng, dynamic=dynamic)
        placed = ring.world_poses(*interpolate_pose(belief_before, belief_after, frac))
        ranges[idx] = r[idx]
        poses[idx] = placed[idx]
        fired[idx] = True
    return fired

"""``vfh``: the Vector Field Histogram VFH+ (Ulrich and Borenstein, ICRA 1998) on the evidence grid.

VFH (Borenstein and Koren, 1991) was made for this robot class and a certainty grid from sonars;
VFH+ refines it. Each control step:

1. the *primary polar histogram*: every cell of the active window (a disc of ``window_m`` round
   the robot, no farther than the goal, the arrival disc left out) adds ``c² (a - b d²)`` to
   the sectors within the enlargement angle ``γ = asin((r_robot + safety_m) / d)`` of its
   direction, where ``d`` is its distance and
   ``c`` its certainty of being an obstacle: here the grid's mass m_O (0 on a cell never seen,
   as VFH's certainty values are; BetP(O) would give such a cell 0.5 and block every unseen
   direction); ``a - b d_max² = 1`` as in VFH+;
2. the *binary histogram*: a sector is blocked above ``tau_high``, free below ``tau_low``, and
   keeps its last state between the two (hysteresis);
3. the *masked histogram*: the sectors the robot cannot reach on its turning circles (radius
   ``v / ω_max`` for the speed it has) past a cell of certainty ``tau_cell`` or more blocked too;
4. the *valleys* (runs of free sectors): a narrow one (at most ``s_max`` sectors) gives its middle,
   a wide one its two edges ``s_max / 2`` in, and the target's direction if that lies between;
5. the candidate of least cost ``mu1 Δ(c, target) + mu2 Δ(c, heading) + mu3 Δ(c, previous)``
   (``mu1 > mu2 + mu3``: goal-oriented);
6. speed from the chosen direction's obstacle density (VFH, 1991):
   ``v = v_max (1 - min(H_c, h_m) / h_m) (1 - |ω| / ω_max)``.

The histogram is compiled (:func:`_polar_kernel`); :func:`polar_histogram_numpy` is its numpy
twin, and ``tests/control/test_vfh.py`` checks that they agree. A step is one compiled call
(:func:`_vfh_command`: the histogram, the selection, whose twin is :meth:`VFHPlus.select_numpy`,
and the command, whose twin is :meth:`VFHPlus.command_numpy`), tested equal to its parts.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from robosim import pioneer
from robosim._jit import njit
from robosim.control.base import Command, Observation
from robosim.control.wrap import mod_turn
from robosim.evidence.base import O

__all__ = ["VFHParams", "VFHPlus", "polar_histogram", "polar_histogram_numpy"]


@dataclass(frozen=True)
class VFHParams:
    """Parameters of VFH+ (the world file's ``controller.params``), with their sources.

    ``sectors``: the histogram's sectors round the robot (72 = 5° each, both papers);
    ``window_m``: the active window's radius (VFH's 33 x 33 cells of 0.1 m reach 1.6 m; at
    1.6 m the robot cycled inside the L of the paper's scene 1, 4 of its 11 scenes reached,
    the walls leaving the window as it backed off; at 2.5 m, 9 of 11: chosen on those scenes);
    ``safety_m``: the safety distance added to the robot's radius (the footprint's,
    0.275 m) in the enlargement angle (VFH+'s ``d_s``; 0.1 m here, the gap the other
    controllers keep); ``magnitude_a``: ``a`` of ``c² (a - b d²)``, ``b`` set by
    ``a - b window_m² = 1`` (VFH+); ``tau_low``, ``tau_high``: the binary histogram's thresholds
    (VFH+'s two-threshold hysteresis; values for m_O in [0, 1], chosen here, the paper's are for
    its integer certainty counts); ``tau_cell``: the certainty from which a cell masks the turning
    circles; ``s_max``: sectors from which a valley is wide (16 at 5°, VFH+); ``mu_target``,
    ``mu_heading``, ``mu_previous``: the cost's weights (5, 2, 2: VFH+'s goal-oriented set);
    ``h_m``: the density at which the speed falls to zero (VFH's ``h_m``, chosen here for m_O);
    ``turn_gain``: rad/s per rad of heading error toward the chosen direction; ``min_speed_mps``:
    VFH's ``V_min``, added after the turn's reduction.
    """

    sectors: int = 72
    window_m: float = 2.5
    safety_m: float = 0.1
    magnitude_a: float = 2.0
    tau_low: float = 2.0
    tau_high: float = 4.0
    tau_cell: float = 0.3
    s_max: int = 16
    mu_target: float = 5.0
    mu_heading: float = 2.0
    mu_previous: float = 2.0
    h_m: float = 8.0
    turn_gain: float = 2.0
    min_speed_mps: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            positive = f.name in ("sectors", "window_m", "magnitude_a", "tau_high", "s_max",
                                  "h_m", "turn_gain")
            if v < 0 or (positive and v <= 0):
                raise ValueError(f"controller.params.{f.name}: must be "
                                 f"{'> 0' if positive else '>= 0'}, got {v}")
        if self.magnitude_a <= 1.0:
            raise ValueError(f"controller.params.magnitude_a: must be > 1 (a - b d_max² = 1), "
                             f"got {self.magnitude_a}")
        if self.tau_low > self.tau_high:
            raise ValueError(f"controller.params.tau_low: must be <= tau_high "
                             f"({self.tau_high}), got {self.tau_low}")


def robot_radius_m() -> float:
    """The robot's radius for VFH+ (m): the footprint's circumscribed circle."""
    return pioneer.FOOTPRINT_RADIUS_M


def enlarge_m(p: VFHParams) -> float:
    """VFH+'s enlargement radius (m): the robot's radius and the safety distance, a cell taken
    as its centre, as on VFH's 0.1 m cells. On cells much coarser than the robot (the paper's
    0.8 m, where a wall may lie 0.57 m from its cell's centre) that leaves the robot too little
    room: VFH+ is meant for its own fine grid, its default (``control.base``)."""
    return robot_radius_m() + p.safety_m


@njit(cache=True, error_model="numpy")
def _wrap1(a):  # pragma: no cover - numba
    # mod_turn: Python's % by comparisons (an fmod costs more than the rest of the wrap).
    return mod_turn(a + math.pi) - math.pi


#: How near (rad) a sector's offset from a cell's direction must come to the enlargement angle
#: before the histogram wraps it exactly: far above the 1e-14 rad by which the unwrapped offset
#: differs from it, so each sector counts as the wrap would count it.
_EDGE_RAD = 1e-9


@njit(cache=True, error_model="numpy", inline="always")
def _add_tested(hist, kk, n, alpha, beta, gamma, mag):  # pragma: no cover - numba
    """``mag`` into sector ``kk`` (``kk % n``) if its centre lies within ``gamma`` of ``beta``."""
    # kk % n without the division (|β| <= π and γ <= π/2 keep kk within a turn of [0, n)).
    k = kk + n if kk < 0 else (kk - n if kk >= n else kk)
    # |kk α - β| < π here (|β| <= π, γ <= π/2): it is the wrapped offset up to 1e-14 rad, so
    # only within _EDGE_RAD of γ is the wrap itself worked out.
    u = abs(kk * alpha - beta)
    if u < gamma - _EDGE_RAD:
        hist[k] += mag
    elif u <= gamma + _EDGE_RAD and abs(_wrap1(k * alpha - beta)) <= gamma:
        hist[k] += mag


@njit(cache=True, error_model="numpy")
def _polar_kernel(m_o, x0, y0, cs, x, y, th, window, r_enl, a, b, r_turn, tau_cell, gx, gy,
                  arrive, hist, limits):  # pragma: no cover - numba
    """The primary polar histogram into ``hist`` (sector ``k`` centred on ``k * 2π / n``,
    world frame) and the turning circles' limits into ``limits`` (right, left: offsets from
    the heading ``th``, rad, in [-π, 0] and [0, π]), from the obstacle masses ``m_o (ny, nx)``
    of the cells whose centres lie within ``window`` (m) of ``(x, y)`` and not within
    ``arrive`` (m) of the goal ``(gx, gy)``."""
    ny, nx = m_o.shape
    n = hist.shape[0]
    alpha = 2.0 * math.pi / n
    inv_alpha = 1.0 / alpha
    for k in range(n):
        hist[k] = 0.0
    phi_r, phi_l = -math.pi, math.pi
    # The centres of the turning circles, right and left of the heading.
    xr, yr = x + r_turn * math.sin(th), y - r_turn * math.cos(th)
    xl, yl = x - r_turn * math.sin(th), y + r_turn * math.cos(th)
    reach2 = (r_turn + r_enl) * (r_turn + r_enl)
    r_lo = max(0, int(math.floor((y - window - y0) / cs)))
    r_hi = min(ny - 1, int(math.floor((y + window - y0) / cs)))
    c_lo = max(0, int(math.floor((x - window - x0) / cs)))
    c_hi = min(nx - 1, int(math.floor((x + window - x0) / cs)))
    for row in range(r_lo, r_hi + 1):
        cy = y0 + (row + 0.5) * cs
        for col in range(c_lo, c_hi + 1):
            c = m_o[row, col]
            if not c > 0.0:
                continue
            cx = x0 + (col + 0.5) * cs
            if (cx - gx) * (cx - gx) + (cy - gy) * (cy - gy) < arrive * arrive:
                continue
            dx, dy = cx - x, cy - y
            d2 = dx * dx + dy * dy
            d = math.sqrt(d2)
            if d > window or d < 1e-9:
                continue
            beta = math.atan2(dy, dx)
            gamma = math.asin(min(1.0, r_enl / d))
            mag = c * c * (a - b * d2)
            # The sectors from k0 to k1 are tested below; a product for the quotient can move
            # k0 (k1) by one only where sector k0 (k1) lies a sector past the edge: untested
            # or tested, it is out.
            k0 = int(math.floor((beta - gamma) * inv_alpha))
            k1 = int(math.ceil((beta + gamma) * inv_alpha))
            # Sectors k0 + 2 .. k1 - 2 lie more than a sector (α, far above _EDGE_RAD and the
            # rounding) inside both ends of [β - γ, β + γ]: added without the test, in runs
            # that need no wrap; the two at each end tested (_add_tested).
            lo, hi = k0 + 2, k1 - 2
            if lo > hi:
                for kk in range(k0, k1 + 1):
                    _add_tested(hist, kk, n, alpha, beta, gamma, mag)
            else:
                _add_tested(hist, k0, n, alpha, beta, gamma, mag)
                _add_tested(hist, k0 + 1, n, alpha, beta, gamma, mag)
                for kk in range(lo, min(hi, -1) + 1):
                    hist[kk + n] += mag
                for kk in range(max(lo, 0), min(hi, n - 1) + 1):
                    hist[kk] += mag
                for kk in range(max(lo, n), hi + 1):
                    hist[kk - n] += mag
                _add_tested(hist, k1 - 1, n, alpha, beta, gamma, mag)
                _add_tested(hist, k1, n, alpha, beta, gamma, mag)
            if c >= tau_cell:
                off = _wrap1(beta - th)
                if off < 0.0 and off > phi_r:
                    if (cx - xr) * (cx - xr) + (cy - yr) * (cy - yr) < reach2:
                        phi_r = off
                elif off > 0.0 and off < phi_l:
                    if (cx - xl) * (cx - xl) + (cy - yl) * (cy - yl) < reach2:
                        phi_l = off
    limits[0] = phi_r
    limits[1] = phi_l


def _wrap(a: np.ndarray | float) -> np.ndarray:
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def polar_histogram_numpy(m_o: np.ndarray, *, x0_m: float, y0_m: float, cell_m: float, x_m: float,
                          y_m: float, heading_rad: float, window_m: float, enlarge_m: float,
                          a: float, b: float, turn_radius_m: float, tau_cell: float,
                          goal_xy: tuple[float, float], arrive_m: float,
                          sectors: int) -> tuple[np.ndarray, float, float]:
    """The numpy twin of :func:`_polar_kernel`: the primary polar histogram ``(sectors,)`` and
    the turning circles' limits (right, left offsets from the heading, rad)."""
    gx, gy = goal_xy
    ny, nx = m_o.shape
    rows, cols = np.nonzero(m_o > 0.0)
    cx = x0_m + (cols + 0.5) * cell_m
    cy = y0_m + (rows + 0.5) * cell_m
    dx, dy = cx - x_m, cy - y_m
    d2 = dx * dx + dy * dy
    d = np.sqrt(d2)
    keep = (d <= window_m) & (d >= 1e-9) & ((cx - gx) ** 2 + (cy - gy) ** 2 >= arrive_m ** 2)
    c, cx, cy, dx, dy, d2, d = (v[keep] for v in (m_o[rows, cols], cx, cy, dx, dy, d2, d))
    beta = np.arctan2(dy, dx)
    gamma = np.arcsin(np.minimum(1.0, enlarge_m / d))
    mag = c * c * (a - b * d2)
    alpha = 2.0 * math.pi / sectors
    centres = np.arange(sectors) * alpha
    inside = np.abs(_wrap(centres[None, :] - beta[:, None])) <= gamma[:, None]
    hist = (inside * mag[:, None]).sum(axis=0)
    off = _wrap(beta - heading_rad)
    s, co = math.sin(heading_rad), math.cos(heading_rad)
    reach2 = (turn_radius_m + enlarge_m) ** 2
    strong = c >= tau_cell
    xr, yr = x_m + turn_radius_m * s, y_m - turn_radius_m * co
    xl, yl = x_m - turn_radius_m * s, y_m + turn_radius_m * co
    right = strong & (off < 0) & ((cx - xr) ** 2 + (cy - yr) ** 2 < reach2)
    left = strong & (off > 0) & ((cx - xl) ** 2 + (cy - yl) ** 2 < reach2)
    phi_r = float(off[right].max()) if right.any() else -math.pi
    phi_l = float(off[left].min()) if left.any() else math.pi
    return hist, phi_r, phi_l


def polar_histogram(obs: Observation, p: VFHParams, turn_radius_m: float
                    ) -> tuple[np.ndarray, float, float]:
    """The compiled primary polar histogram of ``obs``'s grid and the turning limits, as
    :func:`polar_histogram_numpy` gives them. The window reaches no farther than the goal, and
    the cells of the arrival disc (``goal_tolerance_m`` round it) do not count, as for the
    other controllers: the run ends there, and a goal beside walls (a corner of the arena)
    would otherwise lie in a blocked sector for good."""
    return _polar_into(obs, p, turn_radius_m, np.empty(p.sectors), np.empty(2))


def _polar_into(obs: Observation, p: VFHParams, turn_radius_m: float, hist: np.ndarray,
                limits: np.ndarray) -> tuple[np.ndarray, float, float]:
    """:func:`polar_histogram` into the caller's ``hist`` ``(sectors,)`` and ``limits``
    ``(2,)``."""
    grid = obs.grid
    dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
    b = (p.magnitude_a - 1.0) / (p.window_m * p.window_m)
    _polar_kernel(grid.planes[O], float(grid.x_min_m), float(grid.y_min_m),
                  float(grid.cell_size_m), float(obs.x_m), float(obs.y_m),
                  float(obs.heading_rad), float(min(p.window_m, dist_goal)),
                  float(enlarge_m(p)), float(p.magnitude_a), float(b),
                  float(turn_radius_m), float(p.tau_cell), float(obs.goal_xy[0]),
                  float(obs.goal_xy[1]), float(obs.goal_tolerance_m), hist, limits)
    return hist, float(limits[0]), float(limits[1])


def candidate_sectors(free: np.ndarray, *, target: int, s_max: int) -> list[int]:
    """VFH+'s candidate directions (sector indices) from the masked histogram ``free``
    ``(n,)`` bool (True: free): per valley (a circular run of free sectors) its middle if it is
    at most ``s_max`` wide, else its two sectors ``s_max // 2`` in from its edges and the
    ``target`` sector if that lies between them. Every sector free: the target alone."""
    n = len(free)
    if free.all():
        return [target]
    if not free.any():
        return []
    start = int(np.argmin(free))  # a blocked sector: valleys do not wrap past it
    out: list[int] = []
    i = 0
    while i < n:
        k = (start + i) % n
        if not free[k]:
            i += 1
            continue
        j = i
        while j + 1 < n and free[(start + j + 1) % n]:
            j += 1
        width = j - i + 1
        if width <= s_max:
            out.append((start + i + (width - 1) // 2) % n)
        else:
            half = s_max // 2
            out.append((start + i + half) % n)
            out.append((start + j - half) % n)
            rel = (target - start) % n
            if i + half < rel < j - half:
                out.append(target)
        i = j + 1
    return out


@njit(cache=True)
def _sector_d(a, b, n):  # pragma: no cover - numba
    d = abs(a - b) % n
    return min(d, n - d)


@njit(cache=True, error_model="numpy")
def _select_kernel(hist, binary, heading, phi_r, phi_l, tau_low, tau_high, target, head_k,
                   prev_k, s_max, mu1, mu2, mu3, cands):  # pragma: no cover - numba
    """Steps 2-5 in one call: ``binary`` (blocked, updated in place by the thresholds), the
    masked histogram (the sectors outside the turning limits ``phi_r``, ``phi_l`` about
    ``heading`` blocked too), the candidates of :func:`candidate_sectors` (into ``cands``)
    and the index of the first of least cost among them, or -1 when there is none: what
    :meth:`VFHPlus.select_numpy` gives."""
    n = hist.shape[0]
    alpha = 2.0 * math.pi / n
    free = np.empty(n, dtype=np.bool_)
    n_free = 0
    for k in range(n):
        if hist[k] > tau_high:
            binary[k] = True
        elif hist[k] < tau_low:
            binary[k] = False
        off = _wrap1(k * alpha - heading)
        free[k] = not (binary[k] or off < phi_r or off > phi_l)
        n_free += free[k]
    m = 0
    if n_free == n:
        cands[0] = target
        m = 1
    elif n_free > 0:
        start = 0
        while free[start]:
            start += 1
        i = 0
        while i < n:
            if not free[(start + i) % n]:
                i += 1
                continue
            j = i
            while j + 1 < n and free[(start + j + 1) % n]:
                j += 1
            width = j - i + 1
            if width <= s_max:
                cands[m] = (start + i + (width - 1) // 2) % n
                m += 1
            else:
                half = s_max // 2
                cands[m] = (start + i + half) % n
                cands[m + 1] = (start + j - half) % n
                m += 2
                rel = (target - start) % n
                if i + half < rel < j - half:
                    cands[m] = target
                    m += 1
            i = j + 1
    best, best_cost = -1, np.inf
    for q in range(m):
        c = cands[q]
        cost = (mu1 * _sector_d(c, target, n) + mu2 * _sector_d(c, head_k, n)
                + mu3 * _sector_d(c, prev_k, n))
        if cost < best_cost:
            best, best_cost = c, cost
    return best


#: The order of the constants :func:`_vfh_command` takes in one array (``VFHPlus._consts``).
_CONSTS = ("window_m", "enlarge_m", "a", "b", "tau_cell", "tau_low", "tau_high", "s_max",
           "mu_target", "mu_heading", "mu_previous", "h_m", "turn_gain", "min_speed_mps")


@njit(cache=True, error_model="numpy")
def _sector_of(angle, alpha, n):  # pragma: no cover - numba
    """:meth:`VFHPlus.sector_of` (numba's ``round`` of a float is Python's, half to even)."""
    return int(round((angle % (2.0 * math.pi)) / alpha)) % n


@njit(cache=True, error_model="numpy")
def _vfh_command(m_o, x0, y0, cs, x, y, th, gx, gy, arrive, dist_goal, v_now, v_max, w_max,
                 prev, k, hist, limits, binary, cands, out):  # pragma: no cover - numba
    """One VFH+ step in one call: the target's, heading's and previous sectors (``prev`` -1:
    none), :func:`_polar_kernel` into ``hist`` and ``limits``, :func:`_select_kernel`, and for a
    chosen sector the command's speed and turn rate into ``out[0]``, ``out[1]`` (m/s, rad/s),
    by :meth:`VFHPlus.command_numpy`'s expressions; ``k``: the constants in the order of
    :data:`_CONSTS`; ``dist_goal`` (m) from the caller (Python's ``hypot`` is not libm's). The
    chosen sector, or -1 (the Python round the kernel was a fifth of the step)."""
    n = hist.shape[0]
    alpha = 2.0 * math.pi / n
    w_lim = max(w_max, 1e-9)
    r_turn = abs(v_now) / w_lim
    target = _sector_of(math.atan2(gy - y, gx - x), alpha, n)
    head_k = _sector_of(th, alpha, n)
    prev_k = head_k if prev < 0 else prev
    _polar_kernel(m_o, x0, y0, cs, x, y, th, min(k[0], dist_goal), k[1], k[2], k[3], r_turn,
                  k[4], gx, gy, arrive, hist, limits)
    best = _select_kernel(hist, binary, th, limits[0], limits[1], k[5], k[6], target, head_k,
                          prev_k, int(k[7]), k[8], k[9], k[10], cands)
    if best >= 0:
        h_m, turn_gain = k[11], k[12]
        err = _wrap1(best * alpha - th)
        omega = min(max(turn_gain * err, -w_max), w_max)
        density = min(hist[best], h_m)
        v = v_max * (1.0 - density / h_m)
        v = v * (1.0 - abs(omega) / w_max) + k[13]
        v *= max(0.0, math.cos(err))
        out[0] = min(v, v_max, max(dist_goal, 0.05))
        out[1] = omega
    return best


def sector_distance(a: int | np.ndarray, b: int, n: int) -> np.ndarray:
    """VFH+'s Δ: sectors between ``a`` and ``b`` the short way round a histogram of ``n``."""
    d = np.abs(np.asarray(a) - b) % n
    return np.minimum(d, n - d)


class VFHPlus:
    """VFH+ on the evidence grid (see the module's text for the steps and their sources)."""

    name = "vfh"
    params_class = VFHParams

    def __init__(self, **params: float) -> None:
        self.p = VFHParams(**params)
        self.binary = np.zeros(self.p.sectors, dtype=bool)  # True: blocked
        self.previous: int | None = None
        self._cands = np.empty(2 * self.p.sectors, dtype=np.int64)  # <= 3 per valley
        self._hist, self._limits = np.empty(self.p.sectors), np.empty(2)  # made once
        self._out = np.empty(2)
        p = self.p
        # The kernel's constants, in the order of _CONSTS.
        values = {"enlarge_m": enlarge_m(p), "a": p.magnitude_a,
                  "b": (p.magnitude_a - 1.0) / (p.window_m * p.window_m)}
        self._consts = np.array([float(values[f] if f in values else getattr(p, f))
                                 for f in _CONSTS])

    def sector_of(self, angle_rad: float) -> int:
        n = self.p.sectors
        return int(round((angle_rad % (2.0 * math.pi)) / (2.0 * math.pi / n))) % n

    def select_numpy(self, obs: Observation, hist: np.ndarray, phi_r: float, phi_l: float,
                     target: int, heading: int, prev: int) -> int:
        """The numpy twin of :func:`_select_kernel`: steps 2-5, ``self.binary`` updated; the
        chosen sector, or -1."""
        p = self.p
        n = p.sectors
        alpha = 2.0 * math.pi / n
        blocked = np.where(hist > p.tau_high, True, np.where(hist < p.tau_low, False,
                                                             self.binary))
        self.binary = blocked
        off = _wrap(np.arange(n) * alpha - obs.heading_rad)
        masked = blocked | (off < phi_r) | (off > phi_l)
        cands = candidate_sectors(~masked, target=target, s_max=p.s_max)
        if not cands:
            return -1
        c = np.asarray(cands)
        cost = (p.mu_target * sector_distance(c, target, n)
                + p.mu_heading * sector_distance(c, heading, n)
                + p.mu_previous * sector_distance(c, prev, n))
        return int(c[int(np.argmin(cost))])

    def command_numpy(self, obs: Observation, hist: np.ndarray, best: int) -> Command:
        """The plain twin of :func:`_vfh_command`'s last part: the command toward the chosen
        sector ``best`` (its density in ``hist`` setting the speed)."""
        p = self.p
        alpha = 2.0 * math.pi / p.sectors
        err = _wrap_f(best * alpha - obs.heading_rad)
        omega = min(max(p.turn_gain * err, -obs.max_turn_rate_radps), obs.max_turn_rate_radps)
        density = min(float(hist[best]), p.h_m)
        v = obs.max_speed_mps * (1.0 - density / p.h_m)
        v = v * (1.0 - abs(omega) / obs.max_turn_rate_radps) + p.min_speed_mps
        v *= max(0.0, math.cos(err))  # not forward while facing away from the direction
        gx, gy = obs.goal_xy
        dist_goal = math.hypot(gx - obs.x_m, gy - obs.y_m)
        v = min(v, obs.max_speed_mps, max(dist_goal, 0.05))
        return Command(v, omega)

    def __call__(self, obs: Observation) -> Command:
        gx, gy = obs.goal_xy
        x, y = float(obs.x_m), float(obs.y_m)
        grid = obs.grid
        out, hist = self._out, self._hist
        prev = self.previous
        best = _vfh_command(
            grid.planes[O], float(grid.x_min_m), float(grid.y_min_m), float(grid.cell_size_m),
            x, y, float(obs.heading_rad), float(gx), float(gy), float(obs.goal_tolerance_m),
            math.hypot(gx - x, gy - y), float(obs.v_mps), float(obs.max_speed_mps),
            float(obs.max_turn_rate_radps), -1 if prev is None else prev, self._consts, hist,
            self._limits, self.binary, self._cands, out)
        if best < 0:
            # No valley: turn on the spot toward the less dense side (VFH+ stops; turning
            # lets the sonars see round it).
            n = self.p.sectors
            alpha = 2.0 * math.pi / n
            left = hist[(np.arange(n) * alpha - obs.heading_rad) % (2 * math.pi) < math.pi].sum()
            sign = 1.0 if left <= hist.sum() - left else -1.0
            self.previous = None
            return Command(0.0, sign * 0.5 * obs.max_turn_rate_radps)
        self.previous = best
        return Command(float(out[0]), float(out[1]))


def _wrap_f(a: float) -> float:
    """:func:`_wrap` of a float (Python's float ``%`` follows numpy's rule)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi

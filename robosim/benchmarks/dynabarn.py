"""DynaBARN: worlds of cylinders on polynomial trajectories, generated from a seed as the
published generator makes them (``aninair1905/DynaBARN``: ``create_plugin_polynomial.py``,
``polynomial_fit.py``); and BARN's worlds with movers added (``bench barn --movers N``).

A DynaBARN world is the 20 x 20 m square ``[-10, 10]^2`` (inside an arena one metre wider on
every side, walled; everything shifted by 11 m in x and y, so the arena starts at (0, 0)), the
robot starting at the middle of its left side facing +x, the goal at the middle of its right
side: 20 m apart. It holds 2-6 cylinders of radius 0.5 m. Each follows a
polynomial ``y = p(x)`` of order 1-4 fitted through ``order + 1`` random integer points of the
square, from where the curve enters the square to where it leaves it (the direction drawn at
random), through 10 waypoints evenly spaced in x; each leg at a speed drawn from a normal law
(the world's mean speed and spread) over a grid of speeds in the tier's range, as
``calc_time`` draws them. Where the published code differs or is silent, robosim:

- draws a curve again when it leaves the square and comes back (the generator joins the parts
  with a straight chord) or when its random points share an x (the fit is then singular);
- runs each trajectory forth and back (``pingpong``): Gazebo's looped animation jumps from the
  last keyframe to the first, and a jump is no motion a body can make (it may land on the
  robot); back and forth crosses the robot's way as often;
- draws a mover again whose disc at t = 0 lies within 1.5 m of the start;
- draws the number of movers in 2-6 inclusive, its defaults' range (its ``randint(2, 6)``
  gives 2-5).

Tiers are the movers' speeds against the robot's top speed ``v`` (0.5 m/s): ``slower`` legs in
[0.2 v, 0.6 v], ``same`` in [0.8 v, 1.2 v], ``faster`` in [1.4 v, 2.0 v]; the world's mean speed
uniform in its tier's range, its spread uniform in [0.1 v, 0.3 v], the legs' speeds on a grid of
``v / 10``. The trajectories depend on the generator seed and the world's number only, so the
three tiers of a world share its curves and differ in speed alone.

The score is BARN's, ``success * t_opt / clip(t, 2 t_opt, 8 t_opt)``, with ``t_opt`` = 20 m over
the robot's top speed (the published run.py takes the path length as -31 m, which scores every
successful run 0.125; not reproduced).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robosim.benchmarks.barn import barn_score
from robosim.errors import UsageError

#: Half the square's side (m); the arena adds :data:`MARGIN_M` on every side.
HALF_M, MARGIN_M = 10.0, 1.0
RADIUS_M = 0.5
MIN_MOVERS, MAX_MOVERS = 2, 6
MIN_ORDER, MAX_ORDER = 1, 4
WAYPOINTS = 10
TOP_SPEED_MPS = 0.5
#: Leg speeds of each tier as fractions of the robot's top speed.
TIERS: dict[str, tuple[float, float]] = {"slower": (0.2, 0.6), "same": (0.8, 1.2),
                                         "faster": (1.4, 2.0)}
SPREAD = (0.1, 0.3)  #: the world's speed spread, fractions of the top speed
#: DynaBARN's frame is centred on the square; robosim's arena starts at (0, 0), so every
#: point is shifted by this much in x and y (the square is [1, 21]^2 m).
SHIFT_M = HALF_M + MARGIN_M
#: Start and goal in DynaBARN's frame.
START_XY, GOAL_XY = (-HALF_M, 0.0), (HALF_M, 0.0)
T_OPT_S = 2 * HALF_M / TOP_SPEED_MPS
#: The time limit: where BARN's score stops falling (8 t_opt).
MAX_TIME_S = 8 * T_OPT_S
GOAL_TOLERANCE_M = 1.0
#: A mover's disc at t = 0 at least this far from the start (centre to centre, m).
START_CLEAR_M = 1.5
_FINE = 4001  # x samples to find where a curve is inside the square


def _curve(rng: np.random.Generator) -> tuple[list[float], float, float] | None:
    """One trajectory's polynomial (coefficients, highest power first) and its x from / to,
    or ``None`` to draw again."""
    order = int(rng.integers(MIN_ORDER, MAX_ORDER + 1))
    pts = rng.integers(-int(HALF_M), int(HALF_M) + 1, size=(order + 1, 2)).astype(float)
    if len(np.unique(pts[:, 0])) < order + 1:
        return None
    coeffs = np.polyfit(pts[:, 0], pts[:, 1], order)
    x = np.linspace(-HALF_M, HALF_M, _FINE)
    inside = np.abs(np.polyval(coeffs, x)) <= HALF_M
    idx = np.flatnonzero(inside)
    if len(idx) < 2 or idx[-1] - idx[0] + 1 != len(idx):  # none, or it leaves and comes back
        return None
    lo, hi = _edge(coeffs, x, idx[0], -1), _edge(coeffs, x, idx[-1], +1)
    if hi - lo < 2.0:  # a near-vertical sliver: no trajectory across the square
        return None
    if rng.random() < 0.5:
        lo, hi = hi, lo
    return [float(c) for c in coeffs], float(lo), float(hi)


def _edge(coeffs: np.ndarray, x: np.ndarray, i: int, side: int) -> float:
    """Where the curve leaves the square next to sample ``i`` on ``side`` (-1: below, +1:
    above): the square's side, or the root of ``|p| = 10`` between the samples."""
    j = i + side
    if j < 0 or j >= len(x):
        return float(x[i])
    a, b = sorted((x[i], x[j]))
    for level in (HALF_M, -HALF_M):
        roots = np.roots(np.polysub(coeffs, [level]))
        real = roots[np.abs(roots.imag) < 1e-9].real
        hit = real[(real >= a - 1e-12) & (real <= b + 1e-12)]
        if len(hit):
            return float(np.clip(hit[0], -HALF_M, HALF_M))
    return float(x[i])


def _leg_speeds(rng: np.random.Generator, legs: int, *, mean: float, spread: float,
                lo: float, hi: float) -> list[float]:
    """``legs`` speeds (m/s) from the normal law of ``mean`` and ``spread`` over the grid of
    speeds in [lo, hi] a tenth of the top speed apart (``calc_time``'s draw)."""
    step = TOP_SPEED_MPS / 10
    grid = lo + step * np.arange(int(round((hi - lo) / step)) + 1)
    p = np.exp(-0.5 * ((grid - mean) / spread) ** 2)
    return [round(float(v), 4) for v in rng.choice(grid, size=legs, p=p / p.sum())]


def _shifted(coeffs: list[float]) -> list[float]:
    """The coefficients of ``q(x) = p(x - SHIFT_M) + SHIFT_M``: the curve in robosim's frame."""
    q = np.poly1d(coeffs)(np.poly1d([1.0, -SHIFT_M])) + SHIFT_M
    return [float(c) for c in np.atleast_1d(q.coeffs)]


def dynabarn_movers(seed: int, index: int, tier: str) -> tuple[list[dict[str, Any]], float]:
    """The movers of world ``index`` of generator seed ``seed`` in ``tier`` (world-file
    ``movers`` items) and the world's mean speed (m/s)."""
    if tier not in TIERS:
        raise UsageError(f"--tier: {tier!r} is not a tier; expected one of "
                         f"{', '.join(TIERS)} or all")
    geo = np.random.default_rng([seed, index])
    n = int(geo.integers(MIN_MOVERS, MAX_MOVERS + 1))
    curves = []
    while len(curves) < n:
        c = _curve(geo)
        if c is None:
            continue
        coeffs, x0, _ = c
        y0 = float(np.polyval(coeffs, x0))
        if math.hypot(x0 - START_XY[0], y0 - START_XY[1]) < START_CLEAR_M:
            continue
        curves.append(c)
    lo, hi = (f * TOP_SPEED_MPS for f in TIERS[tier])
    spd = np.random.default_rng([seed, index, 1 + list(TIERS).index(tier)])
    mean = round(float(spd.uniform(lo, hi)), 2)
    spread = round(float(spd.uniform(*SPREAD)) * TOP_SPEED_MPS, 3)
    movers = []
    for coeffs, x0, x1 in curves:
        movers.append({
            "radius": RADIUS_M,
            "polynomial": {"coeffs": _shifted(coeffs), "x": [x0 + SHIFT_M, x1 + SHIFT_M],
                           "samples": WAYPOINTS},
            "speed": _leg_speeds(spd, WAYPOINTS - 1, mean=mean, spread=spread, lo=lo, hi=hi),
            "mode": "pingpong",
        })
    return movers, mean


def dynabarn_world_dict(seed: int, index: int, tier: str, *, controller: str = "planner",
                        cell_size_m: float | None = None) -> dict[str, Any]:
    """World ``index`` of generator seed ``seed`` in ``tier`` as a world dict (run seed 0: a
    sweep sets it); ``cell_size_m``: the grid's cell (``None``: the controller's default)."""
    movers, _ = dynabarn_movers(seed, index, tier)
    side = 2 * (HALF_M + MARGIN_M)
    return {
        "name": f"DynaBARN {seed}:{index} {tier}",
        "arena": {"width": side, "height": side},
        "start": {"x": START_XY[0] + SHIFT_M, "y": START_XY[1] + SHIFT_M, "heading": 0.0},
        "goal": {"x": GOAL_XY[0] + SHIFT_M, "y": GOAL_XY[1] + SHIFT_M},
        "movers": movers,
        "seed": 0,
        "controller": {"type": controller},
        **({"grid": {"cell_size": cell_size_m}} if cell_size_m is not None else {}),
        "limits": {"max_time": MAX_TIME_S, "goal_tolerance": GOAL_TOLERANCE_M},
    }


def parse_tiers(text: str) -> list[str]:
    """``--tier``: one tier, or ``all`` (every tier, slower first)."""
    if text == "all":
        return list(TIERS)
    if text not in TIERS:
        raise UsageError(f"--tier: {text!r} is not a tier; expected one of "
                         f"{', '.join(TIERS)} or all")
    return [text]


def score_row(row: dict[str, Any]) -> None:
    """Add BARN's ``time_s`` and ``score`` (t_opt = 20 m over the top speed) to a result row."""
    row["time_s"] = row["sim_time_s"]
    row["score"] = round(barn_score(row["success"], row["time_s"], T_OPT_S), 4)


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Rates over ``rows``: success, collisions with walls and with movers (runs with one),
    timeouts, stuck, the mean score."""
    n = len(rows)

    def rate(pred) -> float:
        return round(sum(map(pred, rows)) / n, 4) if n else 0.0

    return {"runs": n, "success_rate": rate(lambda r: r["success"]),
            "wall_collision_rate": rate(lambda r: r["wall_collisions"] > 0),
            "mover_collision_rate": rate(lambda r: r["mover_collisions"] > 0),
            "timeout_rate": rate(lambda r: r["outcome"] == "timeout"),
            "stuck_rate": rate(lambda r: r["outcome"] == "stuck"),
            "mean_score": round(sum(r["score"] for r in rows) / n, 4) if n else 0.0}


def print_results(rows: list[dict[str, Any]], *, seed: int, controller: str,
                  as_json: bool = False) -> None:
    """The runs and each tier's totals, as a table or JSON."""
    import json

    tiers = list(dict.fromkeys(r["tier"] for r in rows))
    rule = ",".join(dict.fromkeys(str(r["rule"]) for r in rows))  # one: the command's --rule
    totals = [{"summary": True, "tier": t, "generator_seed": seed, "controller": controller,
               "rule": rule,
               "top_speed_mps": TOP_SPEED_MPS, "t_opt_s": T_OPT_S,
               **summarise([r for r in rows if r["tier"] == t])} for t in tiers]
    if as_json:
        print(json.dumps([*rows, *totals]))
        return
    print(f"{'tier':<7} {'world':>5} {'seed':>4} {'movers':>6} {'mean m/s':>8} "
          f"{'outcome':<9} {'time s':>7} {'score':>6}")
    for r in rows:
        print(f"{r['tier']:<7} {r['world_index']:>5} {r['seed']:>4} {r['movers']:>6} "
              f"{r['mean_speed_mps']:>8.2f} {r['outcome']:<9} {r['time_s']:>7.1f} "
              f"{r['score']:>6.3f}")
    for t in totals:
        print(f"DynaBARN {t['tier']}, generator seed {seed}, controller {controller}, rule "
              f"{rule}: "
              f"{t['runs']} runs, success {t['success_rate']:.3f}, mover collision "
              f"{t['mover_collision_rate']:.3f}, wall collision {t['wall_collision_rate']:.3f}"
              f", timeout {t['timeout_rate']:.3f}, stuck {t['stuck_rate']:.3f}, mean score "
              f"{t['mean_score']:.3f} (t_opt {T_OPT_S:g} s)")


# --- BARN with movers --------------------------------------------------------------------------

#: BARN movers: discs of this radius (m) crossing the field side to side, between these
#: heights (m: clear of the start's and the goal's discs), at speeds in this range (fractions of
#: the top speed).
BARN_MOVER_RADIUS_M = 0.2
BARN_MOVER_Y_M = (4.5, 11.5)
BARN_MOVER_X_M = (1.1, 5.4)
BARN_MOVER_SPEED = (0.4, 1.0)


def barn_movers(world_id: int, n: int) -> list[dict[str, Any]]:
    """``n`` movers for BARN world ``world_id``: discs going back and forth across the field at
    a random height, speed and phase, from ``numpy.random.default_rng([world_id, n])``."""
    rng = np.random.default_rng([world_id, n])
    out = []
    for _ in range(n):
        y0, y1 = (round(float(v), 3) for v in rng.uniform(*BARN_MOVER_Y_M, size=2))
        speed = round(float(rng.uniform(*BARN_MOVER_SPEED)) * TOP_SPEED_MPS, 3)
        length = math.hypot(BARN_MOVER_X_M[1] - BARN_MOVER_X_M[0], y1 - y0)
        phase = round(float(rng.uniform(0.0, 2 * length / speed)), 3)
        ends = [[BARN_MOVER_X_M[0], y0], [BARN_MOVER_X_M[1], y1]]
        if rng.random() < 0.5:
            ends.reverse()
        out.append({"radius": BARN_MOVER_RADIUS_M, "path": ends, "speed": speed,
                    "phase": phase})
    return out

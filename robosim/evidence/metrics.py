"""Map quality: pure functions of a grid's masses and the ground truth of its cells.

The truth of a cell is one of :data:`FREE`, :data:`OCCUPIED` (a wall overlaps the cell) or
:data:`UNOBSERVABLE` (free, but no sensor could reach it from anywhere the robot can stand),
int8 codes chosen so that a correct decision equals the truth (``EMPTY == FREE``, ``OBSTACLE ==
OCCUPIED``); :mod:`robosim.world.truth` computes them from a world's walls. Each metric below is a
readable numpy function; :func:`map_metrics` computes them all in one compiled pass over the
cells (the same formulas; tests check they agree), cheap enough to sample during a run.
``docs/maps.md`` gives the formulas.

Notation: ``T`` the truth, ``D`` the decision (:func:`robosim.evidence.base.decide`), ``p`` =
BetP(O) = m_O + m_U / 2, ``y`` = 1 for an occupied cell and 0 for a free one. A rate whose
denominator is empty is NaN.
"""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN, E, O, U, betp_occupied, decide

#: Truth codes (int8), aligned with the decision codes: a right decision equals the truth.
FREE, OCCUPIED, UNOBSERVABLE = np.int8(0), np.int8(1), np.int8(2)

#: BetP(O) is clipped to [LOG_LOSS_EPS, 1 - LOG_LOSS_EPS] in the log loss: DSmH and PCR5 can give a
#: cell BetP exactly 0 or 1, whose loss when wrong would be infinite. With 1e-6 one certain wrong
#: cell costs ln(1e6) = 13.8 nats, the bound the log-odds rule puts on a cell's own log-odds.
LOG_LOSS_EPS = 1e-6

#: The metric names, in the order reports print them (``--json`` keys).
METRIC_NAMES = (
    "coverage", "accuracy", "false_free_rate", "unobservable_decided_empty",
    "false_obstacle_rate", "brier", "log_loss", "mean_conflict", "mean_unknown",
)


def _rate(num: int | float, den: int | float) -> float:
    return float(num) / float(den) if den > 0 else math.nan


def _check(decisions_or_masses: np.ndarray, truth: np.ndarray, *, masses: bool) -> None:
    shape = decisions_or_masses.shape[:-1] if masses else decisions_or_masses.shape
    if shape != truth.shape:
        raise ValueError(f"truth: expected shape {shape}, got {truth.shape}")


def coverage(decisions: np.ndarray, truth: np.ndarray) -> float:
    """Share of the free (reachable) cells the map has decided, empty or obstacle:
    #(T = FREE, D != UNKNOWN) / #(T = FREE). Dimensionless, in [0, 1]."""
    d, t = np.asarray(decisions), np.asarray(truth)
    _check(d, t, masses=False)
    free = t == FREE
    return _rate(np.count_nonzero(free & (d != UNKNOWN)), np.count_nonzero(free))


def accuracy(decisions: np.ndarray, truth: np.ndarray) -> float:
    """Share of right decisions among the decided cells that are free or occupied:
    #(D = T, D != UNKNOWN, T != UNOBSERVABLE) / #(D != UNKNOWN, T != UNOBSERVABLE).
    Decided unobservable cells are counted apart (:func:`unobservable_decided_empty`)."""
    d, t = np.asarray(decisions), np.asarray(truth)
    _check(d, t, masses=False)
    decided = (d != UNKNOWN) & (t != UNOBSERVABLE)
    return _rate(np.count_nonzero(decided & (d == t)), np.count_nonzero(decided))


def false_free_rate(decisions: np.ndarray, truth: np.ndarray) -> float:
    """Share of the occupied cells the map decides empty, the dangerous error:
    #(T = OCCUPIED, D = EMPTY) / #(T = OCCUPIED)."""
    d, t = np.asarray(decisions), np.asarray(truth)
    _check(d, t, masses=False)
    occ = t == OCCUPIED
    return _rate(np.count_nonzero(occ & (d == EMPTY)), np.count_nonzero(occ))


def unobservable_decided_empty(decisions: np.ndarray, truth: np.ndarray) -> int:
    """Count of the cells no sensor could reach that the map decides empty: evidence that did not
    come from the world (e.g. a reading with no echo emptying its beam through a wall)."""
    d, t = np.asarray(decisions), np.asarray(truth)
    _check(d, t, masses=False)
    return int(np.count_nonzero((t == UNOBSERVABLE) & (d == EMPTY)))


def false_obstacle_rate(decisions: np.ndarray, truth: np.ndarray) -> float:
    """Share of the free cells the map decides obstacle: #(T = FREE, D = OBSTACLE) / #(T = FREE)."""
    d, t = np.asarray(decisions), np.asarray(truth)
    _check(d, t, masses=False)
    free = t == FREE
    return _rate(np.count_nonzero(free & (d == OBSTACLE)), np.count_nonzero(free))


def brier(masses: np.ndarray, truth: np.ndarray) -> float:
    """Brier score of p = BetP(O) against the truth over the free and occupied cells:
    mean (p - y)^2. 0 is a perfect map; a map that knows nothing (p = 1/2) scores 1/4."""
    m, t = np.asarray(masses, dtype=np.float64), np.asarray(truth)
    _check(m, t, masses=True)
    known = t != UNOBSERVABLE
    p = betp_occupied(m)[known]
    y = (t[known] == OCCUPIED).astype(np.float64)
    return float(np.mean((p - y) ** 2)) if p.size else math.nan


def log_loss(masses: np.ndarray, truth: np.ndarray, *, eps: float = LOG_LOSS_EPS) -> float:
    """Log loss (nats) of p = BetP(O) against the truth over the free and occupied cells:
    -mean[y ln p + (1 - y) ln(1 - p)], p clipped to [eps, 1 - eps] (see :data:`LOG_LOSS_EPS`).
    A map that knows nothing scores ln 2 = 0.693."""
    m, t = np.asarray(masses, dtype=np.float64), np.asarray(truth)
    _check(m, t, masses=True)
    known = t != UNOBSERVABLE
    p = np.clip(betp_occupied(m)[known], eps, 1.0 - eps)
    y = t[known] == OCCUPIED
    return float(-np.mean(np.where(y, np.log(p), np.log1p(-p)))) if p.size else math.nan


def mean_conflict(conflict_sum: float, fusions: int) -> float:
    """Mean conflict mass K = aE·bO + aO·bE of a grid's cell fusions (the mass DSmH moves to
    E ∪ O, Dempster discards and PCR5 redistributes): the accumulated sum over the fusions
    divided by their number (``EvidenceGrid(track_conflict=True)`` keeps both)."""
    return _rate(conflict_sum, fusions)


def mean_unknown(masses: np.ndarray, truth: np.ndarray) -> float:
    """Mean m_U = m(E ∪ O) over the free and occupied cells (1: nothing known)."""
    m, t = np.asarray(masses, dtype=np.float64), np.asarray(truth)
    _check(m, t, masses=True)
    mu = m[..., U][t != UNOBSERVABLE]
    return float(mu.mean()) if mu.size else math.nan


def metrics_numpy(masses: np.ndarray, truth: np.ndarray, *, conflict_sum: float = math.nan,
                  fusions: int = 0) -> dict[str, float]:
    """Every metric of :data:`METRIC_NAMES` by the numpy functions above (the reference of
    :func:`map_metrics`)."""
    d = decide(masses)
    return {
        "coverage": coverage(d, truth), "accuracy": accuracy(d, truth),
        "false_free_rate": false_free_rate(d, truth),
        "unobservable_decided_empty": unobservable_decided_empty(d, truth),
        "false_obstacle_rate": false_obstacle_rate(d, truth),
        "brier": brier(masses, truth), "log_loss": log_loss(masses, truth),
        "mean_conflict": mean_conflict(conflict_sum, fusions),
        "mean_unknown": mean_unknown(masses, truth),
    }


# --- the compiled pass --------------------------------------------------------------------------

#: Slots of the tally :func:`_tally` fills.
_N_FREE, _N_OCC, _N_UNOBS, _FREE_DECIDED, _FREE_OBST, _FREE_EMPTY, _OCC_EMPTY, _OCC_OBST, \
    _UNOBS_EMPTY, _BRIER, _LOSS, _MU = range(12)


@njit(cache=True, error_model="numpy")
def _tally(me, mo, mu, truth, eps, out, q):
    """Counts and sums of every metric in one pass over the cells (masses as three 2-D planes);
    the decisions computed from the masses as ``evidence.decide`` does. The log loss is left to
    numpy: ``q`` receives, per cell, the clipped probability given to the truth (1 where
    unobservable), whose logarithms numpy takes with SIMD instructions (measured at 19,200 cells:
    numpy's logarithms 0.04-0.07 ms, a scalar ``log`` in this loop 0.19 ms)."""
    # Scalar accumulators, not ``out[k] += ...``: with the stores to ``q`` in the loop the
    # compiler cannot keep array slots in registers (they might alias), which made the pass
    # five times slower.
    n_free = n_occ = n_unobs = free_decided = free_obst = free_empty = 0
    occ_empty = occ_obst = unobs_empty = 0
    brier = mu_sum = 0.0
    ny, nx = truth.shape
    for i in range(ny):
        for j in range(nx):
            t = truth[i, j]
            e, o, u = me[i, j], mo[i, j], mu[i, j]
            is_o = (o > e) & (o > u)
            is_e = (e > o) & (e > u)
            if t == 2:
                n_unobs += 1
                unobs_empty += is_e
                q[i, j] = 1.0
                continue
            p = o + 0.5 * u
            pc = min(max(p, eps), 1.0 - eps)
            mu_sum += u
            if t == 1:
                brier += (p - 1.0) * (p - 1.0)
                q[i, j] = pc
                n_occ += 1
                occ_empty += is_e
                occ_obst += is_o
            else:
                brier += p * p
                q[i, j] = 1.0 - pc
                n_free += 1
                free_decided += is_e | is_o
                free_obst += is_o
                free_empty += is_e
    out[:] = 0.0
    out[_N_FREE], out[_N_OCC], out[_N_UNOBS] = n_free, n_occ, n_unobs
    out[_FREE_DECIDED], out[_FREE_OBST], out[_FREE_EMPTY] = free_decided, free_obst, free_empty
    out[_OCC_EMPTY], out[_OCC_OBST], out[_UNOBS_EMPTY] = occ_empty, occ_obst, unobs_empty
    out[_BRIER], out[_MU] = brier, mu_sum


def _run_tally(me: np.ndarray, mo: np.ndarray, mu: np.ndarray, truth: np.ndarray,
               eps: float) -> np.ndarray:
    acc = np.empty(12)
    q = np.empty(truth.shape)
    _tally(me, mo, mu, truth, float(eps), acc, q)
    acc[_LOSS] = -float(np.sum(np.log(q)))
    return acc


def map_metrics(masses: np.ndarray, truth: np.ndarray, *, conflict_sum: float = math.nan,
                fusions: int = 0, eps: float = LOG_LOSS_EPS) -> dict[str, float]:
    """Every metric of :data:`METRIC_NAMES` for ``masses (ny, nx, 3)`` against ``truth (ny, nx)``
    (codes :data:`FREE`, :data:`OCCUPIED`, :data:`UNOBSERVABLE`), in one compiled pass; the
    conflict from a grid's accumulated ``conflict_sum`` and number of ``fusions`` (NaN when not
    recorded). Plus the cell counts ``n_free``, ``n_occupied``, ``n_unobservable``."""
    m = np.asarray(masses, dtype=np.float64)
    t = np.ascontiguousarray(truth, dtype=np.int8)
    _check(m, t, masses=True)
    if m.ndim != 3:
        raise ValueError(f"masses: expected shape (ny, nx, 3), got {m.shape}")
    acc = _run_tally(m[..., E], m[..., O], m[..., U], t, eps)
    out = _from_tally(acc)
    out["mean_conflict"] = mean_conflict(conflict_sum, fusions)
    return out


def grid_metrics(grid, truth: np.ndarray) -> dict[str, float]:
    """:func:`map_metrics` of an :class:`~robosim.evidence.grid.EvidenceGrid` (its planes read in
    place, no copy), with its recorded conflict if it tracks it."""
    planes = grid._m  # (3, ny, nx), each plane contiguous: the fast layout for the pass
    t = np.ascontiguousarray(truth, dtype=np.int8)
    if t.shape != grid.shape:
        raise ValueError(f"truth: expected shape {grid.shape}, got {t.shape}")
    acc = _run_tally(planes[0], planes[1], planes[2], t, LOG_LOSS_EPS)
    out = _from_tally(acc)
    out["mean_conflict"] = (mean_conflict(grid.conflict_sum, grid.updates)
                            if grid.track_conflict else math.nan)
    return out


def _from_tally(acc: np.ndarray) -> dict[str, float]:
    n_free, n_occ, n_unobs = acc[_N_FREE], acc[_N_OCC], acc[_N_UNOBS]
    known = n_free + n_occ
    decided = acc[_FREE_DECIDED] + acc[_OCC_EMPTY] + acc[_OCC_OBST]
    return {
        "coverage": _rate(acc[_FREE_DECIDED], n_free),
        "accuracy": _rate(acc[_FREE_EMPTY] + acc[_OCC_OBST], decided),
        "false_free_rate": _rate(acc[_OCC_EMPTY], n_occ),
        "unobservable_decided_empty": int(acc[_UNOBS_EMPTY]),
        "false_obstacle_rate": _rate(acc[_FREE_OBST], n_free),
        "brier": _rate(acc[_BRIER], known),
        "log_loss": _rate(acc[_LOSS], known),
        "mean_conflict": math.nan,
        "mean_unknown": _rate(acc[_MU], known),
        "n_free": int(n_free), "n_occupied": int(n_occ), "n_unobservable": int(n_unobs),
    }


# --- a changing world ---------------------------------------------------------------------------
#
# Against the truth at the sample's time, given as masks of the grid's shape: ``truth`` (the
# codes above, from the walls alone), ``mover_now`` (cells a mover overlaps now) and
# ``mover_recent`` (cells a mover overlapped at some time in the last few seconds, ``now``
# included). ``docs/dynamic.md`` gives the formulas.

#: The names of :func:`dynamic_metrics`' rates, in the order reports print them.
DYNAMIC_METRIC_NAMES = ("ghost_rate", "mover_recall", "moving_precision", "moving_recall")

#: The label of a moving cell (``robosim.evidence.adapt.MOVING``), beside the decisions.
_MOVING = 3


def _masks(labels: np.ndarray, *masks: np.ndarray) -> tuple[np.ndarray, ...]:
    d = np.asarray(labels)
    out = []
    for m in masks:
        m = np.asarray(m)
        if m.shape != d.shape:
            raise ValueError(f"truth mask: expected shape {d.shape}, got {m.shape}")
        out.append(m.astype(bool, copy=False) if m.dtype != np.bool_ else m)
    return (d, *out)


def ghost_rate(decisions: np.ndarray, truth: np.ndarray, mover_now: np.ndarray) -> float:
    """Share of the cells the map decides obstacle that hold neither a wall nor a mover now:
    #(D = OBSTACLE, T != OCCUPIED, not mover_now) / #(D = OBSTACLE). The trail a mover leaves in
    a map that does not forget. ``decisions``: the paper's three (what the controllers read)."""
    d, wall, now = _masks(decisions, np.asarray(truth) == OCCUPIED, mover_now)
    obst = d == OBSTACLE
    return _rate(np.count_nonzero(obst & ~wall & ~now), np.count_nonzero(obst))


def mover_recall(labels: np.ndarray, mover_now: np.ndarray) -> float:
    """Share of the cells a mover holds now that the map calls obstacle or moving:
    #(mover_now, L in {OBSTACLE, MOVING}) / #(mover_now). ``labels``: the decisions, or the
    grid's labels with its moving cells (``EvidenceGrid.labels``)."""
    d, now = _masks(labels, mover_now)
    return _rate(np.count_nonzero(now & ((d == OBSTACLE) | (d == _MOVING))),
                 np.count_nonzero(now))


def moving_precision(labels: np.ndarray, mover_recent: np.ndarray) -> float:
    """Share of the cells labelled moving that a mover held recently:
    #(L = MOVING, mover_recent) / #(L = MOVING)."""
    d, recent = _masks(labels, mover_recent)
    mov = d == _MOVING
    return _rate(np.count_nonzero(mov & recent), np.count_nonzero(mov))


def moving_recall(labels: np.ndarray, mover_recent: np.ndarray) -> float:
    """Share of the cells a mover held recently that are labelled moving:
    #(L = MOVING, mover_recent) / #(mover_recent). Bounded by what the sonars saw: a cell a
    mover crossed out of every beam cannot be labelled."""
    d, recent = _masks(labels, mover_recent)
    return _rate(np.count_nonzero((d == _MOVING) & recent), np.count_nonzero(recent))


def wall_metrics(masses: np.ndarray, truth: np.ndarray, mover_recent: np.ndarray, *,
                 conflict_sum: float = math.nan, fusions: int = 0) -> dict[str, float]:
    """The static metrics (:func:`map_metrics`) on the walls alone: over the cells no mover held
    recently, against the walls' truth, so that neither a mover nor the trail it has just left
    counts as a wall or as free space."""
    m = np.asarray(masses, dtype=np.float64)
    t, recent = np.asarray(truth), np.asarray(mover_recent, dtype=bool)
    _check(m, t, masses=True)
    if recent.shape != t.shape:
        raise ValueError(f"mover_recent: expected shape {t.shape}, got {recent.shape}")
    keep = ~recent
    return map_metrics(m[keep][None], t[keep][None], conflict_sum=conflict_sum,
                       fusions=fusions)


def dynamic_metrics(masses: np.ndarray, labels: np.ndarray, truth: np.ndarray,
                    mover_now: np.ndarray, mover_recent: np.ndarray) -> dict[str, float]:
    """:data:`DYNAMIC_METRIC_NAMES` of a map against the truth at one time: ``masses (ny, nx,
    3)``, ``labels (ny, nx)`` (the grid's labels; its decisions if it has no moving label),
    the walls' ``truth`` and the movers' masks (bool); the ghost rate on the decisions, which
    the controllers read."""
    decisions = decide(np.asarray(masses, dtype=np.float64))
    return {
        "ghost_rate": ghost_rate(decisions, truth, mover_now),
        "mover_recall": mover_recall(labels, mover_now),
        "moving_precision": moving_precision(labels, mover_recent),
        "moving_recall": moving_recall(labels, mover_recent),
    }

"""An evidence grid that adapts to a changing world: conflict by kind, forgetting, ``moving``.

Three options of :class:`~robosim.evidence.grid.EvidenceGrid`, each off by default (with all
off the grid computes exactly what it computes without them):

- **Conflict by kind** (Moras, Cherfaoui, Bonnifait, ICRA 2011). The conflict of fusing a cell's
  masses ``a`` with a reading's ``b`` is ``K = a_E b_O + a_O b_E``; its two terms say different
  things. ``K_EO = a_E b_O``: the cell was empty and now echoes (something arrived);
  ``K_OE = a_O b_E``: it was an obstacle and a beam now passes through it (something left).
  Each cell keeps both as layers, remembered with a half-life ``T`` (s):
  ``K <- max(K * 2^(-dt / T), k)`` for the conflict ``k`` of each fusion of the cell, so a layer
  holds the largest recent conflict, decayed since; it stays in [0, 1] and many small conflicts
  (sonar noise on a wall) do not add up to a large one.
- **Forgetting** (discounting toward ignorance with time; contextual discounting, Kurdej,
  Moras, Cherfaoui, Bonnifait, IJAR 2014). Over ``dt`` seconds each cell's masses become
  ``m_E <- a_E m_E``, ``m_O <- a_O m_O``, ``m_U <- 1 - m_E - m_O``, with
  ``a_E = exp(-r_E dt)`` and ``a_O = exp(-r_O dt)``. With ``r_E = r_O = r`` this is classical
  discounting, ``m(A) <- a m(A)`` for A != U, ``m(U) <- 1 - a (1 - m(U))``. With two rates it is
  the contextual discounting of Mercier, Quost and Denoeux (2008) on the frame {E, O}, that
  Kurdej et al. apply to grids: a rate for each context, here the obstacle mass forgotten at
  ``r_O`` and the empty mass at ``r_E``, so that a map can let what moves (obstacles) fade faster
  than free space. A cell a mover left loses its obstacle mass, and the empty readings that
  follow make it empty again even under a rule that cannot revise a certain cell (Dempster's:
  ``m_O = 1`` stays 1 whatever the readings).
- **Moving**: a cell whose remembered conflict of either kind reaches ``moving_threshold`` is
  labelled :data:`MOVING` by :meth:`EvidenceGrid.labels` (beside the paper's three decisions,
  which :meth:`EvidenceGrid.decisions` keeps as they are).

Time enters by :meth:`EvidenceGrid.age` ``(dt_s)``, which the simulation calls once per control
step before fusing the ring's readings. It touches only the cells inside the rectangle that
readings have reached so far (every cell outside is vacuous with no conflict, which neither
forgetting nor decay changes), in one compiled pass (``grid._age``) whose numpy twin is
:func:`age_numpy`. This module is plain numpy: the world schema reads its defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robosim.evidence.base import decide

#: The label of a cell whose recent conflict marks it as mobile (int8, beside ``EMPTY``,
#: ``OBSTACLE``, ``UNKNOWN`` = 0, 1, 2).
MOVING = np.int8(3)


@dataclass(frozen=True)
class AdaptParams:
    """The adaptive grid's options (all off by default).

    ``conflict_kinds``: keep K_EO and K_OE per cell (and the ``moving`` label). ``half_life_s``:
    how long a remembered conflict takes to halve, s (> 0). ``forget_empty_per_s``,
    ``forget_obstacle_per_s``: the rates r_E, r_O at which the empty and the obstacle masses are
    forgotten, 1/s (>= 0; 0: kept). ``moving_threshold``: the remembered conflict from which a
    cell is labelled moving, in (0, 1]."""

    conflict_kinds: bool = False
    half_life_s: float = 2.0
    forget_empty_per_s: float = 0.0
    forget_obstacle_per_s: float = 0.0
    moving_threshold: float = 0.3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.half_life_s) and self.half_life_s > 0.0):
            raise ValueError(f"half_life_s: must be a finite number > 0, got {self.half_life_s}")
        for name in ("forget_empty_per_s", "forget_obstacle_per_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v}")
        if not (0.0 < self.moving_threshold <= 1.0):
            raise ValueError(f"moving_threshold: must lie in (0, 1], got {self.moving_threshold}")

    @property
    def forgets(self) -> bool:
        """Whether either mass is forgotten with time."""
        return self.forget_empty_per_s > 0.0 or self.forget_obstacle_per_s > 0.0

    @property
    def on(self) -> bool:
        """Whether the grid must be aged (:meth:`EvidenceGrid.age`) as time passes."""
        return self.conflict_kinds or self.forgets

    def factors(self, dt_s: float) -> tuple[float, float, float]:
        """(a_E, a_O, c) over ``dt_s`` seconds: the factors on the empty and obstacle masses and
        on the remembered conflict (``2^(-dt / half_life)``)."""
        return (math.exp(-self.forget_empty_per_s * dt_s),
                math.exp(-self.forget_obstacle_per_s * dt_s),
                math.exp(-math.log(2.0) * dt_s / self.half_life_s))


# --- the numpy references ------------------------------------------------------------------------


def conflict_kinds(prev: np.ndarray, new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K_EO, K_OE) = (a_E b_O, a_O b_E) of fusing masses ``new (..., 3)`` into ``prev (..., 3)``
    (dimensionless, their sum is the conflict K)."""
    a, b = np.asarray(prev, float), np.asarray(new, float)
    return a[..., 0] * b[..., 1], a[..., 1] * b[..., 0]


def remember(kept: np.ndarray, conflict: np.ndarray) -> np.ndarray:
    """A conflict layer after one fusion: the larger of what it kept and the fusion's conflict
    (the decay between fusions is :func:`age_numpy`'s)."""
    return np.maximum(kept, conflict)


def discount(masses: np.ndarray, *, a_empty: float, a_obstacle: float) -> np.ndarray:
    """Masses ``(..., 3)`` discounted toward ignorance: m_E a_E, m_O a_O, the rest to m_U (with
    a_E = a_O = a: classical discounting by 1 - a; two factors: contextual discounting)."""
    m = np.array(masses, dtype=np.float64)
    m[..., 0] *= a_empty
    m[..., 1] *= a_obstacle
    m[..., 2] = 1.0 - m[..., 0] - m[..., 1]
    return m


def age_numpy(planes: np.ndarray, k_eo: np.ndarray | None, k_oe: np.ndarray | None, *,
              a_empty: float, a_obstacle: float, c: float, forget: bool) -> np.ndarray:
    """The numpy twin of the compiled ageing over a whole grid: ``planes (3, ny, nx)`` discounted
    in place when ``forget`` (masses below ``kernels.TINY`` flushed to 0, as after a fusion) and
    the conflict layers, when given, multiplied by ``c`` in place; returns the decisions."""
    from robosim.evidence.kernels import TINY  # numba is loaded on first use only

    if forget:
        e, o = planes[0] * a_empty, planes[1] * a_obstacle
        e[e < TINY] = 0.0
        o[o < TINY] = 0.0
        planes[0], planes[1] = e, o
        planes[2] = 1.0 - e - o
    if k_eo is not None:
        k_eo *= c
        k_oe *= c
    return decide(np.moveaxis(planes, 0, -1))


def labels_numpy(decisions: np.ndarray, k_eo: np.ndarray, k_oe: np.ndarray, *,
                 threshold: float) -> np.ndarray:
    """The decisions ``(ny, nx)`` int8 with :data:`MOVING` where max(K_EO, K_OE) >= threshold."""
    out = np.array(decisions, dtype=np.int8)
    out[np.maximum(k_eo, k_oe) >= threshold] = MOVING
    return out

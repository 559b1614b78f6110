"""The path down a cost-to-go field: from a cell, step by step to the goal.

:func:`descend` follows the field from a start cell: each step goes to the 8-neighbour ``n``
that minimises ``field[n] + step(here, n)`` (the step's cost as the wavefront counts it:
the mean of the two cells' costs, times :data:`~robosim.paths.base.SQRT2` for a diagonal, a
diagonal only where both cells beside it are passable), among the neighbours whose value is
below the current one, until the goal (value 0) or no neighbour lies lower. On a field that
is final along the way (:mod:`robosim.paths.wavefront`, or a repaired one below its bound) that
is a cheapest path to the goal; the values strictly fall, so it ends. Pure: numpy arrays in,
an array out; units are cells (:mod:`robosim.paths.base`).
"""

from __future__ import annotations

import numpy as np

from robosim.paths.base import SQRT2

__all__ = ["descend"]

_STEPS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def descend(field: np.ndarray, cost: np.ndarray, *, start_rc: tuple[int, int],
            below: float = np.inf) -> np.ndarray:
    """The cells ``(k, 2)`` (row, col; int64) of the path down ``field (ny, nx)`` over the
    traversal ``cost (ny, nx)`` from ``start_rc`` (see the module): ``start_rc`` first, the
    goal cell last when it is reached. Only values below ``below`` are read as final (a kept
    field settled only that far; the steps never climb, so from a final start they read no
    other). Empty ``(0, 2)`` when the start's value is not finite or not below ``below``."""
    f = np.asarray(field, dtype=np.float64)
    c = np.asarray(cost, dtype=np.float64)
    if f.shape != c.shape or f.ndim != 2:
        raise ValueError(f"descend: field {f.shape} and cost {c.shape} must be one (ny, nx)")
    ny, nx = f.shape
    r, col = int(start_rc[0]), int(start_rc[1])
    if not (0 <= r < ny and 0 <= col < nx):
        raise ValueError(f"descend: start cell {start_rc} outside the grid {f.shape}")
    here = f[r, col]
    if not (here < np.inf and here < below):
        return np.zeros((0, 2), dtype=np.int64)
    path = [(r, col)]
    while here > 0.0:
        best, best_rc = np.inf, None
        for k, (dr, dc) in enumerate(_STEPS):
            rr, cc = r + dr, col + dc
            if not (0 <= rr < ny and 0 <= cc < nx) or not f[rr, cc] < here:
                continue
            if k >= 4 and not (c[r, cc] < np.inf and c[rr, col] < np.inf):
                continue  # no corner cutting, as the wavefront
            step = 0.5 * (c[r, col] + c[rr, cc]) * (SQRT2 if k >= 4 else 1.0)
            if f[rr, cc] + step < best:
                best, best_rc = f[rr, cc] + step, (rr, cc)
        if best_rc is None:  # no neighbour lower: a local minimum of a field not final here
            break
        r, col = best_rc
        here = f[r, col]
        path.append(best_rc)
    return np.array(path, dtype=np.int64).reshape(-1, 2)

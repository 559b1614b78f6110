"""The HTML replay's layers of a changing world: K_EO, K_OE, the ``moving`` label, the movers.

:mod:`robosim.viz.html` replays a trace reading by reading; where the run's grid has its
adaptive options on (:mod:`robosim.evidence.adapt`) the replay ages the grid before each reading
as the run does, and this module records what the page needs beyond the masses:

- :class:`LayerRecorder`: per rule, the cells whose K_EO, K_OE (quantised to
  1 / :data:`LAYER_QUANT`) or ``moving`` label changed at each reading (the layers decay every
  step, so a whole-grid comparison, not the reading's cells);
- :class:`MassDiff`: with forgetting, every cell's masses change as time passes, so the cells
  recorded at a reading are those whose quantised masses or decision differ from the last
  recorded (the page rebuilds a frame from changes);
- :func:`mover_truth_stream`: the cells a mover holds at each reading (the truth the label is
  scored against, :func:`robosim.world.movers.mover_mask`), from the trace's mover states.

Each gives change records ``(reading, cell, q)`` (reading indices, flat cell indices, ``q``
``(n, 4)`` uint16: K_EO, K_OE, moving for a layer stream; 1 for a held cell, 0 for a freed one,
in the first column of the movers'), which :mod:`robosim.viz.html` keeps as a rule's stream and
the page decodes as it decodes the masses.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from robosim.evidence.grid import EvidenceGrid
    from robosim.sim.trace import Trace
    from robosim.world.schema import World

#: The conflict layers are quantised to multiples of 1 / LAYER_QUANT: coarser than the masses
#: (1e-4), since a layer decays at every step and each quantum crossed is a record.
LAYER_QUANT = 100


def _records(k: int, idx: np.ndarray, q: np.ndarray, out: list[tuple[Any, ...]]) -> None:
    if len(idx):
        out.append((np.full(len(idx), k, dtype=np.int32), idx.astype(np.int64),
                    q.astype(np.uint16)))


Records = tuple[np.ndarray, np.ndarray, np.ndarray]


def _joined(records: list[tuple[Any, ...]]) -> Records:
    if not records:
        return (np.zeros(0, np.int32), np.zeros(0, np.int64), np.zeros((0, 4), np.uint16))
    return tuple(np.concatenate([r[i] for r in records]) for i in range(3))  # type: ignore


class LayerRecorder:
    """The change records of one rule's conflict layers and ``moving`` label, reading by
    reading (call :meth:`record` after each reading's fusions)."""

    def __init__(self, grid: EvidenceGrid) -> None:
        ny, nx = grid.shape
        self._last = np.zeros((ny * nx, 4), dtype=np.uint16)
        self._records: list[tuple[Any, ...]] = []

    def record(self, k: int, grid: EvidenceGrid) -> None:
        """Record the cells whose layers changed at reading ``k``."""
        from robosim.evidence.adapt import MOVING

        q = np.zeros_like(self._last)
        q[:, 0] = np.rint(grid.conflict_eo.ravel() * LAYER_QUANT)
        q[:, 1] = np.rint(grid.conflict_oe.ravel() * LAYER_QUANT)
        q[:, 2] = (grid.labels().ravel() == MOVING)
        idx = np.nonzero(np.any(q != self._last, axis=1))[0]
        self._last[idx] = q[idx]
        _records(k, idx, q[idx], self._records)

    def records(self) -> Records:
        """(reading, cell, q) of every change recorded, in order."""
        return _joined(self._records)


class MassDiff:
    """The cells whose quantised masses, conflict or decision changed since they were last
    recorded: what a reading changed, and what forgetting changed as time passed."""

    def __init__(self, shape: tuple[int, int], *, quantise: Callable[[np.ndarray], np.ndarray],
                 one: int) -> None:
        """``quantise``: masses to uint16 as the page stores them; ``one``: a mass of 1 so
        quantised."""
        ny, nx = shape
        self._quantise = quantise
        self._q = np.zeros((ny * nx, 4), dtype=np.uint16)
        self._q[:, 2] = one  # vacuous: m_U = 1
        self._dec = np.full(ny * nx, 2, dtype=np.uint8)  # unknown

    def changed(self, planes: np.ndarray, conflict: np.ndarray,
                dec: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(flat cell indices, their quantised (m_E, m_O, m_U, conflict), their decisions) of
        the cells that differ from what was last recorded; those become the last recorded."""
        _q = self._quantise
        q = np.stack([_q(planes[0].ravel()), _q(planes[1].ravel()), _q(planes[2].ravel()),
                      _q(conflict.ravel())], axis=1)
        d = np.asarray(dec, dtype=np.uint8).ravel()
        idx = np.nonzero(np.any(q != self._q, axis=1) | (d != self._dec))[0]
        self._q[idx], self._dec[idx] = q[idx], d[idx]
        return idx.astype(np.int64), q[idx], d[idx]


def mover_truth(world: World, trace: Trace, grid: EvidenceGrid) -> Records:
    """The cells a mover of ``world`` holds at each reading of ``trace`` (its recorded mover
    states) on ``grid``'s cells, as change records: 1 where a mover arrived, 0 where it left."""
    from robosim.world.movers import Shapes, mover_mask

    shapes = Shapes.of(world)
    kw = {"shape": grid.shape, "x_min_m": grid.x_min_m, "y_min_m": grid.y_min_m,
          "cell_m": grid.cell_size_m}
    last = np.zeros(grid.shape[0] * grid.shape[1], dtype=bool)
    records: list[tuple[Any, ...]] = []
    for k in range(len(trace.mover_states)):
        now = mover_mask(shapes, trace.mover_states[k], **kw).ravel()
        idx = np.nonzero(now != last)[0]
        q = np.zeros((len(idx), 4), dtype=np.uint16)
        q[:, 0] = now[idx]
        last = now
        _records(k, idx, q, records)
    return _joined(records)


def layer_meta(grid: EvidenceGrid) -> dict[str, Any]:
    """What the page needs to draw the layers: their quantum and the label's threshold."""
    return {"quant": LAYER_QUANT, "threshold": grid.adaptive.moving_threshold,
            "half_life_s": grid.adaptive.half_life_s}

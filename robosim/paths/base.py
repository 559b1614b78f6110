"""The paths stage's contract: units, the records of the field's repair, its status names.

Units: grid cells throughout. A cell's cost is that of entering it, in units of one empty cell
(``>= 0``, ``inf`` = impassable); a step between side neighbours costs the mean of the two
cells' costs, a diagonal step :data:`SQRT2` times that mean, and only where both cells beside
it are passable (no corner cutting). A field holds, per cell, the cost of its cheapest
8-connected path to the goal cell (``inf``: none). Arrays are ``(ny, nx)``, indexed ``[row,
col]`` as the evidence grid is; a flat index is ``row * nx + col``. Metres enter only through
the ``*_cells_for`` helpers of :mod:`robosim.paths.traversal`.

The repair (:func:`robosim.paths.repair.repair_field`) works on flat arrays of the *padded*
grid: one impassable cell on every side, ``n = (ny + 2) * (nx + 2)`` cells, the padded index of
(row, col) ``(row + 1) * (nx + 2) + col + 1`` (no neighbour then needs a bounds check). Its
inputs and outputs are the named records below (numba compiles them as structs of their
fields: no cost inside compiled code); the status names say what a negative status means.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "REPAIR_BAD_CELL",
    "REPAIR_BAD_COST",
    "REPAIR_GOAL_BLOCKED",
    "REPAIR_GOAL_FLIPPED",
    "REPAIR_USE_DIJKSTRA",
    "SQRT2",
    "RepairArrays",
    "RepairRequest",
    "RepairResult",
    "RepairScratch",
]

#: The length of a diagonal step relative to a side step.
SQRT2 = math.sqrt(2.0)

# The repair's status (RepairResult.status): the cells set again (the work, >= 0), or one of
# these. Consecutive negative integers, so that "status < 0" is "not repaired".
#: A cost is NaN or negative (nothing repaired: the caller reports the bad input).
REPAIR_BAD_COST = -1
#: Costs the repair cannot take (see :data:`robosim.paths.repair.RATIO_MIN`), or its queue's
#: space ran out: compute the field with :func:`robosim.paths.wavefront.dijkstra`.
REPAIR_USE_DIJKSTRA = -2
#: The goal's passability changed since the field kept: call again with ``fresh``.
REPAIR_GOAL_FLIPPED = -3
#: The goal is impassable, and was for the field kept: the field is inf everywhere already.
#: The core's own: the repair reports it as 0 cells set.
REPAIR_GOAL_BLOCKED = -4
#: A changed cell's index lies outside the grid (nothing repaired).
REPAIR_BAD_CELL = -5


class RepairArrays(NamedTuple):
    """What a :class:`~robosim.paths.repair.CostToGo` keeps between repairs, flat arrays of the
    padded grid (``(n,)`` unless said), changed in place."""

    #: float64: the costs ``field`` and ``parents`` were made for.
    old_costs: np.ndarray
    #: float64: receives the call's costs.
    costs: np.ndarray
    #: float64: the cost-to-go of each cell, repaired in place.
    field: np.ndarray
    #: int64: the padded index of the neighbour whose step gave each cell its value, -1 none.
    parents: np.ndarray
    #: int64 and float64: the queue left by the last repair (cells and keys, sorted by key),
    #: of which :attr:`RepairRequest.ncarry` entries hold; receive this repair's.
    carry_cells: np.ndarray
    carry_keys: np.ndarray
    #: ``(2,)`` float64: bounds on the costs' finite range (at most the least, at least the
    #: greatest), widened by the changed cells and returned in it.
    span: np.ndarray


class RepairScratch(NamedTuple):
    """The repair's scratch space, kept by the caller (allocating it for each call cost more
    than a small repair); ``n`` padded cells, ``q`` the queue's entries."""

    #: ``(2, n)`` uint8, zero (and left zero): the cells near a change, the cells invalidated.
    marks: np.ndarray
    #: ``(2, n)`` int64: the seeds' cells, the stack of invalidated cells.
    cells: np.ndarray
    #: ``(2 n,)`` int64 and float64: the wavefront's seeds, cells and keys.
    seed_cells: np.ndarray
    seed_keys: np.ndarray
    #: ``(2, q)`` int64: the queue's links (next entry, cell); ``(q,)`` float64: its keys.
    links: np.ndarray
    keys: np.ndarray


class RepairRequest(NamedTuple):
    """One repair: the costs, the goal, how far the field must be final."""

    #: ``(ny, nx)`` float64: the cost of each cell (>= 0, inf impassable).
    cost: np.ndarray
    #: The goal cell, a padded index.
    goal: int
    #: True: the field afresh (nothing kept is read); False: the kept field repaired.
    fresh: bool
    #: The entries of the last repair's queue in :attr:`RepairArrays.carry_cells` (0: none).
    ncarry: int
    #: The robot's cell, a padded index (< 0: none, the field final below ``limit``).
    robot: int
    #: With ``robot``: the field is final below the robot cell's value plus this (cost units).
    margin: float
    #: Without ``robot``: the field is final below this (inf: the whole field).
    limit: float
    #: int64 flat indices into ``cost``: every cell whose cost may differ from the kept ones
    #: (a cell more is harmless), of which ``nchanged`` are read; ``nchanged`` < 0: every
    #: cell is compared.
    changed: np.ndarray
    nchanged: int


class RepairResult(NamedTuple):
    """What a repair returns."""

    #: The cells set again (the work, >= 0), or a ``REPAIR_*`` status (< 0).
    status: int
    #: The entries now in :attr:`RepairArrays.carry_cells` and ``carry_keys``.
    ncarry: int
    #: Every value of the field below this is final; every other cell's final value is at
    #: least this (inf: the whole field is final).
    bound: float

"""The paths stage's contract: units, the diagonal step, the cells-changed convention.

Units: grid cells throughout. A cell's cost is that of entering it, in units of one empty cell
(``>= 0``, ``inf`` = impassable); a step between side neighbours costs the mean of the two
cells' costs, a diagonal step :data:`SQRT2` times that mean, and only where both cells beside
it are passable (no corner cutting). A field holds, per cell, the cost of its cheapest
8-connected path to the goal cell (``inf``: none). Arrays are ``(ny, nx)``, indexed ``[row,
col]`` as the evidence grid is; a flat index is ``row * nx + col``. Metres enter only through
the ``*_cells_for`` helpers of :mod:`robosim.paths.traversal`.
"""

from __future__ import annotations

import math

__all__ = ["SQRT2"]

#: The length of a diagonal step relative to a side step.
SQRT2 = math.sqrt(2.0)

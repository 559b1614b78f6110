"""The egocentric patch: the evidence grid seen from the robot, as a learner's image.

A patch is ``(3, n, n)`` float32: planes m_E, m_O, m_U (the grid's order), row ``r`` along the
robot's left (+y of its frame) and column ``c`` along its forward axis (+x), the robot at the
patch's centre, cells ``cell_m`` metres wide. Patch cell (r, c) takes the masses of the grid
cell holding its centre, ``((c - (n - 1) / 2) cell_m, (r - (n - 1) / 2) cell_m)`` in the
robot's frame (nearest neighbour: no blending of beliefs); off the grid it is vacuous
(0, 0, 1), as everything is before a sonar sees it.
"""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit

__all__ = ["egocentric_patch", "egocentric_patch_numpy"]


@njit(cache=True)
def _patch(planes, x_min, y_min, cs, x, y, th, cell_m, out):
    ny, nx = planes.shape[1], planes.shape[2]
    n = out.shape[1]
    half = 0.5 * (n - 1)
    # Grid coordinates (in cells) are linear in (r, c): step them instead of rotating each.
    k = cell_m / cs
    uc, vc = math.cos(th) * k, math.sin(th) * k  # one patch column on, in grid cells
    ur, vr = -vc, uc  # one patch row on
    u0 = (x - x_min) / cs - half * (uc + ur)
    v0 = (y - y_min) / cs - half * (vc + vr)
    for r in range(n):
        for c in range(n):
            # floor, not int(): int() rounds toward zero and would fold the row and column
            # just outside the grid's lower and left edges onto its first cells.
            j = math.floor(u0 + r * ur + c * uc)
            i = math.floor(v0 + r * vr + c * vc)
            if 0 <= i < ny and 0 <= j < nx:
                out[0, r, c] = planes[0, i, j]
                out[1, r, c] = planes[1, i, j]
                out[2, r, c] = planes[2, i, j]
            else:
                out[0, r, c] = 0.0
                out[1, r, c] = 0.0
                out[2, r, c] = 1.0


def egocentric_patch(planes: np.ndarray, *, x_min_m: float, y_min_m: float, grid_cell_m: float,
                     pose: tuple[float, float, float], n_cells: int,
                     cell_m: float) -> np.ndarray:
    """The ``(3, n_cells, n_cells)`` float32 patch (see the module's docstring) of the grid
    whose masses are ``planes`` (``(3, ny, nx)``, as ``EvidenceGrid.planes``; lower-left corner
    at (``x_min_m``, ``y_min_m``), cells ``grid_cell_m`` metres) around ``pose`` (x m, y m,
    heading rad), patch cells ``cell_m`` metres wide. A new array."""
    out = np.empty((3, n_cells, n_cells), dtype=np.float32)
    x, y, th = pose
    _patch(planes, float(x_min_m), float(y_min_m), float(grid_cell_m), float(x), float(y),
           float(th), float(cell_m), out)
    return out


def egocentric_patch_numpy(planes: np.ndarray, *, x_min_m: float, y_min_m: float,
                           grid_cell_m: float, pose: tuple[float, float, float], n_cells: int,
                           cell_m: float) -> np.ndarray:
    """:func:`egocentric_patch` written plainly in numpy: the reference the compiled one is
    tested against (the same cells, up to a point on a cell edge)."""
    x, y, th = pose
    offsets = (np.arange(n_cells) - 0.5 * (n_cells - 1)) * cell_m
    ly, lx = np.meshgrid(offsets, offsets, indexing="ij")  # [r, c]: left, forward
    wx = x + math.cos(th) * lx - math.sin(th) * ly
    wy = y + math.sin(th) * lx + math.cos(th) * ly
    j = np.floor((wx - x_min_m) / grid_cell_m).astype(int)
    i = np.floor((wy - y_min_m) / grid_cell_m).astype(int)
    ny, nx = planes.shape[1:]
    inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
    out = np.zeros((3, n_cells, n_cells))
    out[2] = 1.0
    out[:, inside] = planes[:, i[inside], j[inside]]
    return out.astype(np.float32)

"""``robosim grid GRID.npz``: a saved grid (``run --save-grid``, ``map --save-grid``) read back
by its one loader (:func:`robosim.evidence.grid_file.load_grid`), summarised, and drawn as a
PNG. The command line declares the options (``robosim.cli``); this module does the work."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

#: The longer side of the picture at most, pixels: cells are enlarged by the largest whole
#: factor that keeps it within this (as ``robosim map``'s picture).
MAX_PICTURE_PX = 1600


def grid_picture(masses: np.ndarray, *, max_px: int = MAX_PICTURE_PX) -> np.ndarray:
    """The masses ``(ny, nx, 3)`` as an RGB image ``(H, W, 3)`` uint8, +y up, each cell the
    blend of its masses (``robosim.viz.colours.mass_colors``), enlarged by a whole factor that
    keeps the longer side within ``max_px`` (or 1)."""
    from robosim.viz.colours import mass_colors

    ny, nx = masses.shape[:2]
    k = max(1, max_px // max(nx, ny))
    img = mass_colors(masses)[::-1]
    return np.ascontiguousarray(np.repeat(np.repeat(img, k, axis=0), k, axis=1))


def grid_summary(grid: Any, *, path: Path) -> dict[str, Any]:
    """What ``robosim grid`` prints of ``grid`` (a :class:`~robosim.evidence.grid_file.
    SavedGrid` read from ``path``): its placement, the counts of each decision and truth code,
    and the mean of each mass."""
    ny, nx = grid.shape
    dec = np.bincount(grid.decisions.ravel().astype(np.int64), minlength=3)
    tru = np.bincount(grid.truth.ravel().astype(np.int64), minlength=3)
    mean = grid.masses.reshape(-1, 3).mean(axis=0)
    return {
        "grid": str(path), "world": grid.world, "rule": grid.rule,
        "nx": nx, "ny": ny, "cell_size_m": grid.cell_size_m,
        "x_min_m": grid.x_min_m, "y_min_m": grid.y_min_m,
        "x_max_m": grid.x_min_m + nx * grid.cell_size_m,
        "y_max_m": grid.y_min_m + ny * grid.cell_size_m,
        "decisions": {"empty": int(dec[0]), "obstacle": int(dec[1]), "unknown": int(dec[2])},
        "truth": {"free": int(tru[0]), "occupied": int(tru[1]), "unobservable": int(tru[2])},
        "mean_masses": {"m_E": float(mean[0]), "m_O": float(mean[1]), "m_U": float(mean[2])},
    }


def grid_command(*, grid: Path, png: Path | None = None,
                 on_written: Callable[[Path], None] | None = None) -> dict[str, Any]:
    """Load the saved grid at ``grid`` (checked whole), write its picture to ``png`` if given
    (the path checked before the grid is read, and refused when it is the grid itself); returns
    :func:`grid_summary`."""
    from robosim.evidence.grid_file import load_grid
    from robosim.outputs import check_not_inputs, check_output_file

    out = None if png is None else check_output_file(Path(png), "png", "--png")
    g = load_grid(grid)
    check_not_inputs([("--png", out)])
    if out is not None:
        from robosim.viz.writers import PngWriter

        try:
            with PngWriter(out) as w:
                w.write(grid_picture(g.masses))
        except OSError as exc:  # disk full, read-only: the writer has removed its temporary
            from robosim.outputs import output_error

            raise output_error(exc, f"PNG {out}") from None
        (on_written or (lambda p: None))(out)
    return grid_summary(g, path=Path(grid))


def grid_text(out: dict[str, Any]) -> str:
    """:func:`grid_summary` as a few lines of text."""
    d, t, m = out["decisions"], out["truth"], out["mean_masses"]
    return "\n".join([
        f"grid           {out['grid']}: {out['world']}, rule {out['rule']}",
        f"cells          {out['nx']} x {out['ny']} of {out['cell_size_m']:g} m, from "
        f"({out['x_min_m']:g}, {out['y_min_m']:g}) to ({out['x_max_m']:g}, "
        f"{out['y_max_m']:g}) m",
        f"decisions      {d['empty']} empty, {d['obstacle']} obstacle, {d['unknown']} unknown",
        f"truth          {t['free']} free, {t['occupied']} occupied, {t['unobservable']} "
        "unobservable",
        f"mean masses    m_E {m['m_E']:.3f}, m_O {m['m_O']:.3f}, m_U {m['m_U']:.3f}",
    ])

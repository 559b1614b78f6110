"""``robosim map LOG``: a recorded log mapped, scored against its yardstick, and written out.

The command line declares the options (``robosim.cli``); this module does the work with them as
keywords: every output path is checked before the log is read, the log is checked whole before
any fusion (the first pass of :func:`~robosim.logs.mapping.map_log`), then mapped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robosim.errors import UsageError
from robosim.logs.base import read_log
from robosim.logs.mapping import (
    LogMap,
    log_path,
    map_log,
    map_picture,
    settings_from_sets,
    write_png,
)

#: The default cell side of ``robosim map``, metres.
DEFAULT_CELL_M = 0.1

#: What the ``codes`` entry of a log's ``--save-grid`` file says.
GRID_CODES = ("masses[..., k]: k = 0 m_E, 1 m_O, 2 m_U; decisions: 0 empty, 1 obstacle, "
              "2 unknown; truth: 0 free, 1 occupied, 2 unobservable, the log's yardstick "
              "(docs/real.md; all 2 for a log with no laser returns); rows along +y from y_min_m")


def log_truth(lm: LogMap, path: Path) -> np.ndarray:
    """The yardstick's truth codes over the cells of the log's grid; all UNOBSERVABLE for a
    log with no laser scans (there is nothing to build it from)."""
    from robosim.evidence.metrics import UNOBSERVABLE
    from robosim.logs.yardstick import build_yardstick

    g = lm.grid
    if not lm.survey.scans["laser"]:
        return np.full(g.shape, UNOBSERVABLE, dtype=np.int8)
    ys = build_yardstick(read_log(path, fmt=lm.fmt), x_min_m=g.x_min_m, y_min_m=g.y_min_m,
                         cell_size_m=g.cell_size_m, shape=g.shape,
                         max_range_m=lm.settings.laser.max_range)
    return ys.truth(g.shape)


def map_command(*, log: Path, fmt: str = "auto", rule: str | None = None,
                cell_size_m: float | None = None, sets: Sequence[tuple[str, Any]] = (),
                png: Path | None = None, html: Path | None = None,
                html_budget_bytes: int = 3_000_000, save_grid: Path | None = None,
                metrics: bool = False,
                write_replay: Callable[..., dict] | None = None,
                write_laser: Callable[..., dict] | None = None,
                on_written: Callable[[Path], None] | None = None) -> dict[str, Any]:
    """Map ``log`` and write what is asked; returns the map's statistics (``stats``) and, with
    ``metrics``, its scores against the yardstick (``metrics``). ``write_replay(path, trace,
    truth)`` writes the HTML replay of a sonar log, ``write_laser`` (the keywords of
    :func:`~robosim.logs.laser_replay.write_laser_html`) a laser log's (the command line's,
    which report their warnings); ``rule`` defaults to the grid's default rule."""
    from robosim.atomic import check_output_path
    from robosim.evidence.base import DEFAULT_RULE

    said = on_written or (lambda p: None)
    outs = {opt: check_output_path(p, option=opt) for opt, p in
            (("--png", png), ("--html", html), ("--save-grid", save_grid)) if p is not None}
    if len(set(outs.values())) != len(outs):
        raise UsageError("--png, --html, --save-grid: the same file given to two")
    settings = settings_from_sets(sets)
    cs = DEFAULT_CELL_M if cell_size_m is None else float(cell_size_m)
    if not (math.isfinite(cs) and cs > 0.0):
        raise UsageError(f"--cell-size: expected a number > 0 m, got {cell_size_m}")
    log = Path(log)
    scans = None
    if html is not None:  # a laser log's replay records its scans as they are fused
        from robosim.logs.laser_replay import ScanRecorder

        scans = ScanRecorder()
    lm = map_log(log, fmt=fmt, rule=rule or DEFAULT_RULE, cell_size_m=cs, settings=settings,
                 track_conflict=metrics, on_record=scans,
                 on_survey=None if scans is None else scans.expect)
    out: dict[str, Any] = {"log": str(log), **lm.stats()}
    truth = None
    if metrics or save_grid is not None or html is not None:
        truth = log_truth(lm, log)
    if metrics:
        from robosim.evidence.metrics import grid_metrics

        if not lm.survey.scans["laser"]:
            raise UsageError("--metrics: the yardstick is built from laser returns; this log "
                             "has none")
        out["metrics"] = grid_metrics(lm.grid, truth)
    if png is not None:
        write_png(outs["--png"], map_picture(lm.grid, path_xy=log_path(log, fmt=lm.fmt)))
        said(outs["--png"])
    if save_grid is not None:
        from robosim.atomic import save_npz_atomic

        g = lm.grid
        save_npz_atomic(outs["--save-grid"], {
            "masses": g.copy_masses(), "decisions": np.array(g.decisions()), "truth": truth,
            "x_min_m": np.array(g.x_min_m), "y_min_m": np.array(g.y_min_m),
            "cell_size_m": np.array(g.cell_size_m), "rule": np.array(g.rule),
            "world": np.array(log.name), "codes": np.array(GRID_CODES),
        })
        said(outs["--save-grid"])
    if html is not None and scans is not None and lm.survey.scans["laser"]:
        from robosim.logs.laser_replay import write_laser_html

        (write_laser or write_laser_html)(outs["--html"], lm, scans, name=log.name, truth=truth,
                                          budget_bytes=html_budget_bytes)
        said(outs["--html"])
    elif html is not None:
        from robosim.logs.replay import log_trace

        trace = log_trace(lm, log, name=log.name)
        if write_replay is None:
            from robosim.viz.html import write_html

            write_html(outs["--html"], trace, None, budget_bytes=html_budget_bytes,
                       truth=truth)
        else:
            write_replay(outs["--html"], trace, truth)
        said(outs["--html"])
    return out


def map_text(out: dict[str, Any]) -> str:
    """The statistics of :func:`map_command` as a few lines of text."""
    g, c = out["grid"], out["cells"]
    beams = ", ".join(f"{n} {k} beams" for k, n in out["beams"].items() if n)
    scans = ", ".join(f"{n} {k} readings" for k, n in out["scans"].items() if n)
    lines = [
        f"log            {out['log']} ({out['format']}): {out['records']} records, {scans}, "
        f"{beams} ({out['returns']} returns), {out['duration_s']:.0f} s, "
        f"{out['path_length_m']:.1f} m driven",
        f"map            {out['rule']}, {g['nx']} x {g['ny']} cells of {out['cell_size_m']} m "
        f"from ({g['x_min_m']}, {g['y_min_m']}) m: {c['empty']} empty, {c['obstacle']} "
        f"obstacle, {c['unknown']} unknown; {out['fusions']} cell fusions",
        f"time           {out['seconds']['check']:.2f} s reading and checking the log, "
        f"{out['seconds']['fuse']:.2f} s mapping it",
    ]
    return "\n".join(lines)

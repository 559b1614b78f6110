"""A laser log's HTML replay (``robosim map LOG --html``): the map scan by scan, and a cell
inspector that recomputes a clicked cell's fusions from the log's own beams.

While :func:`~robosim.logs.mapping.map_log` fuses the log, a :class:`ScanRecorder` keeps every
scan (the laser's origin and heading, float64, and its ranges) and, every ``step`` scans, a
snapshot: the cells whose *display* state changed since the last one, m_E and m_O quantised to
1/:data:`QUANT` (uint8) and the decision (uint8). ``step`` is the count of scans over
:data:`MAX_SNAPSHOTS` when the first pass's survey is given (:meth:`ScanRecorder.expect`), and
doubles whenever that many snapshots are held (pairs merged), so memory and time stay bounded on
any log's length.

The page (:func:`build_laser_html`) keeps a *key frame* every k snapshots, k the least that fits
the size budget: each key frame holds the cells changed since the previous one (cell indices
delta-coded, a byte each with escapes, then deflated). Between key frames the map is not drawn;
each key frame draws its scan (every beam to its return, or dashed where none). For the cell
inspector the page keeps every beam of every scan: the ranges as integers of the coarsest unit
of :data:`RANGE_UNITS` in which every return is exact (one division gives back the float64 the
log's decimal text gave: CARMEN's centimetres), delta-coded along each scan, and the origins as
float64. The page walks a beam's ray by the arithmetic of
:func:`robosim.evidence.laser_model.update_rays` (ported to ``replay.js``) and fuses by the
rule's twin, so the inspector's masses are the map's, not the quantised ones
(``tests/logs/test_laser_replay.py`` checks them against Python's in Chromium). When even one
key frame does not fit beside the beams, the beams are dropped (a warning; the inspector then
shows the quantised masses and says so).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robosim.errors import UsageError
from robosim.logs.base import LASER, SONAR, Record
from robosim.logs.mapping import LogMap, scan_origin

#: Masses of the page's layers are multiples of 1/QUANT (uint8).
QUANT = 250
#: The most snapshots a :class:`ScanRecorder` holds before it halves them.
MAX_SNAPSHOTS = 256
#: Candidate units of the stored ranges, metres, coarsest first (CARMEN logs: centimetres).
RANGE_UNITS = (0.01, 0.001, 0.0001)


@dataclass
class _Chunk:
    scan: int  # the scan after which the snapshot was taken
    cell: np.ndarray  # flat cell indices, sorted
    e: np.ndarray  # uint8
    o: np.ndarray  # uint8
    dec: np.ndarray  # uint8


def _merge(*chunks: _Chunk) -> _Chunk:
    """``chunks`` in order as one change record at the last one's scan (for a cell changed in
    several, the last value)."""
    cell = np.concatenate([c.cell for c in chunks])
    _, first_rev = np.unique(cell[::-1], return_index=True)
    last = len(cell) - 1 - first_rev  # sorted by cell
    return _Chunk(scan=chunks[-1].scan, cell=cell[last],
                  **{k: np.concatenate([getattr(c, k) for c in chunks])[last]
                     for k in ("e", "o", "dec")})


@dataclass
class ScanRecorder:
    """``map_log``'s ``on_record`` hook for the replay (see the module's docstring); records
    other than laser scans are counted (``others``) and otherwise ignored."""

    max_snapshots: int = MAX_SNAPSHOTS
    step: int = 1
    origins: list[tuple[float, float, float]] = field(default_factory=list)
    robot: list[tuple[float, float, float]] = field(default_factory=list)
    ranges: list[np.ndarray] = field(default_factory=list)
    times_s: list[float] = field(default_factory=list)
    angles: np.ndarray | None = None
    chunks: list[_Chunk] = field(default_factory=list)
    others: int = 0
    _prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def expect(self, survey: Any) -> None:
        """Snapshot every ``ceil(scans / (max_snapshots - 1))`` scans (fewer than
        ``max_snapshots``: none merged), from the first pass's survey (else ``step`` starts at 1
        and doubles: three times the snapshots on Freiburg 079). A log the page cannot show
        (both sensors, or two lasers) is refused here, before any fusion."""
        if survey.scans[LASER] and survey.scans[SONAR]:
            raise UsageError("--html: this log holds both laser scans and sonar readings; the "
                             "replay shows one sensor (write --png or --save-grid)")
        if survey.laser_angles_change_line is not None:
            raise UsageError(f"--html: line {survey.laser_angles_change_line}: the laser's beam "
                             "angles differ from the first scan's; the replay needs one laser")
        self.step = max(1, math.ceil(survey.scans[LASER] / (self.max_snapshots - 1)))

    def __post_init__(self) -> None:
        if self.max_snapshots < 2 or self.max_snapshots % 2:
            raise ValueError(f"max_snapshots: an even number >= 2, got {self.max_snapshots}")

    def __call__(self, rec: Record, grid: Any) -> None:
        if rec.kind != LASER:
            self.others += 1
            return
        angles = rec.mounts[:, 2]
        if self.angles is None:
            self.angles = np.array(angles, dtype=np.float64)
        elif not np.array_equal(angles, self.angles):
            raise UsageError(f"--html: line {rec.line}: the laser's beam angles differ from the "
                             "first scan's; the replay needs one laser")
        self.origins.append(scan_origin(rec))
        self.robot.append(tuple(float(v) for v in rec.pose))
        self.ranges.append(np.array(rec.ranges_m, dtype=np.float64))
        self.times_s.append(float(rec.time_s))
        if len(self.origins) % self.step == 0:
            self.snapshot(grid)

    def snapshot(self, grid: Any) -> None:
        """Record the cells whose quantised state changed since the last snapshot."""
        planes = grid.planes  # (3, ny, nx), a view
        e = np.rint(planes[0] * QUANT).astype(np.uint8).ravel()
        o = np.rint(planes[1] * QUANT).astype(np.uint8).ravel()
        dec = grid.decisions().view(np.uint8).ravel()  # int8 0..2: the same bytes
        if self._prev is None:
            pe, po, pd = np.zeros_like(e), np.zeros_like(o), np.full_like(dec, 2)
        else:
            pe, po, pd = self._prev
        changed = e != pe
        changed |= o != po
        changed |= dec != pd
        idx = np.flatnonzero(changed)
        dec = dec.copy()  # the grid's own array changes with the next scan
        self.chunks.append(_Chunk(len(self.origins) - 1, idx, e[idx], o[idx], dec[idx]))
        self._prev = (e, o, dec)
        if len(self.chunks) >= self.max_snapshots:
            self.chunks = [_merge(a, b) for a, b in zip(self.chunks[::2], self.chunks[1::2],
                                                        strict=True)]
            self.step *= 2

    def finish(self, grid: Any) -> None:
        """Take the last snapshot, after the last scan, if it was not taken."""
        if self.origins and (not self.chunks or self.chunks[-1].scan != len(self.origins) - 1):
            self.snapshot(grid)


def _range_codes(ranges: np.ndarray, max_range_m: float) -> tuple[np.ndarray, float]:
    """Ranges ``(n, b)`` as integer codes of the coarsest unit of :data:`RANGE_UNITS` in which
    every return decodes exactly (``code / (1 / unit)``, the float64 the log's decimal text
    gives), uint16 when they fit, else uint32, no return the dtype's largest value; and the unit
    (m). A log none of whose units is exact (binary floats, as a ROS bag's) keeps its ranges
    as float64 (unit 0, no return -1)."""
    ret = ranges < max_range_m
    for unit in RANGE_UNITS:
        per_m = round(1.0 / unit)
        codes = np.rint(np.where(ret, ranges, 0.0) * per_m)
        if codes.max(initial=0.0) >= 2**32 - 1 or not np.all(codes[ret] / per_m == ranges[ret]):
            continue
        dtype = np.uint16 if codes.max(initial=0.0) < 2**16 - 1 else np.uint32
        return np.where(ret, codes, np.iinfo(dtype).max).astype(dtype), unit
    return np.where(ret, ranges, -1.0), 0.0


#: The deflate level of the page's blobs: level 9 took 7.6 s on Intel's cell deltas at 0.05 m
#: for 1% less than level 6's 0.25 s (loaded machine).
ZLIB_LEVEL = 6


def _b64(arr: np.ndarray) -> str:
    """Little-endian bytes of ``arr``, deflated, base64 (what ``replay.js`` decodes)."""
    import base64
    import zlib

    raw = np.ascontiguousarray(arr).astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()
    return base64.b64encode(zlib.compress(raw, ZLIB_LEVEL)).decode("ascii")


def _escaped(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Non-negative integers as uint8, 255 standing for the next of the uint32 escapes (cell
    deltas are mostly small: 17% less deflated than uint32, and deflated 30 times faster)."""
    v = np.asarray(values, dtype=np.int64)
    return np.minimum(v, 255).astype(np.uint8), v[v >= 255].astype(np.uint32)


def _frames_of(n_chunks: int, every: int) -> np.ndarray:
    """Chunk indices kept as key frames: every ``every``-th, ending on the last."""
    f = np.arange(every - 1, n_chunks, every, dtype=np.int64)
    if not len(f) or f[-1] != n_chunks - 1:
        f = np.append(f, n_chunks - 1)
    return f


def _frame_blobs(chunks: list[_Chunk], every: int) -> tuple[np.ndarray, dict[str, str]]:
    """The key frames' scans and their change records (cells delta-coded within a frame)."""
    keep = _frames_of(len(chunks), every)
    merged: list[_Chunk] = []
    start = 0
    for j in keep:
        merged.append(_merge(*chunks[start:j + 1]))
        start = j + 1
    off = np.zeros(len(merged) + 1, dtype=np.uint32)
    off[1:] = np.cumsum([len(c.cell) for c in merged])
    small, big = _escaped(np.concatenate([np.diff(c.cell, prepend=0) for c in merged]))
    cat = {k: np.concatenate([getattr(c, k) for c in merged]) for k in ("e", "o", "dec")}
    scans = np.array([c.scan for c in merged], dtype=np.uint32)
    return scans, {"r0_off": _b64(off), "r0_dcell": _b64(small), "r0_dcell_big": _b64(big),
                   "r0_e": _b64(cat["e"]), "r0_o": _b64(cat["o"]), "r0_dec": _b64(cat["dec"])}


def laser_page_meta(lm: LogMap, rec: ScanRecorder, *, name: str, truth: np.ndarray,
                    max_range_m: float) -> dict[str, Any]:
    """The page's ``meta`` (the keys ``replay.js`` reads) for a mapped laser log."""
    g = lm.grid
    ny, nx = g.shape
    free, occ, free_ne = g._scan_masses(lm.laser)  # the rule's caps, as update_scan uses
    first = lm.first_pose
    n = len(rec.origins)
    t = np.asarray(rec.times_s)
    return {
        "format": 1, "kind": "laser_log", "run_rule": g.rule, "world": name, "rules": [g.rule],
        "outcome": "log", "success": False, "sim_time_s": float(t[-1] - t[0]) if n else 0.0,
        "path_length_m": lm.survey.path_m,
        "dt_s": float(t[-1] - t[0]) / max(1, n - 1) if n else 0.1,  # the mean scan interval
        "controller": "a recorded log", "seed": "-",
        "arena_m": [nx * g.cell_size_m, ny * g.cell_size_m],
        "arena_origin_m": [g.x_min_m, g.y_min_m],
        "grid": {"nx": nx, "ny": ny, "cs": g.cell_size_m, "x_min": g.x_min_m, "y_min": g.y_min_m},
        "model": {}, "walls": [], "start": list(first), "goal": None,
        "n_readings": n, "n_sonars": 0, "quant": QUANT,
        "planner_cost": "not recorded (a recorded log has no planner)",
        "laser": {"angles": [float(a) for a in (rec.angles if rec.angles is not None else [])],
                  "range_max": float(max_range_m)},
        "laser_model": {"eps": lm.laser.eps_m, "free": free, "occ": occ, "free_ne": free_ne,
                        "max_range": float(max_range_m)},
        "truth_blob": True,
        "n_truth_cells": int(truth.size),
    }


def build_laser_html(lm: LogMap, rec: ScanRecorder, *, name: str, truth: np.ndarray,
                     budget_bytes: int) -> tuple[str, dict[str, Any]]:
    """The replay page of a laser log mapped as ``lm`` with ``rec`` recording, within
    ``budget_bytes``; returns the page and how it was made (``every``: key frames every k
    snapshots, ``scans_per_frame``, ``exact``, ``bytes``). Over the budget: key frames thinned
    (warning), then the beams dropped (warning);
    :class:`~robosim.viz.html.ReplayTooLarge` if even that does not fit."""
    from robosim.viz.html import ReplayTooLarge, render_html

    rec.finish(lm.grid)
    n = len(rec.origins)
    if n == 0 or rec.angles is None:
        raise UsageError("--html: the log holds no laser scans")
    settings = lm.settings.laser
    mx = float(settings.max_range if settings.max_range is not None
               else lm.survey.max_range_m[LASER])
    meta = laser_page_meta(lm, rec, name=name, truth=truth, max_range_m=mx)
    ranges = np.stack(rec.ranges)
    codes, unit = _range_codes(ranges, mx)
    scan_poses = np.asarray(rec.origins, dtype=np.float64)
    fixed = {
        "robot": _b64(np.asarray(rec.robot, dtype=np.float32)),
        "truth": _b64(np.asarray(truth, dtype=np.uint8).ravel()),
    }
    # The beams, exactly: codes as deltas along each scan (modulo the dtype: they compress
    # better), the origins float64.
    if unit:
        bits = 8 * codes.dtype.itemsize
        delta = (np.diff(codes.astype(np.int64), axis=1, prepend=0) % 2**bits).astype(codes.dtype)
    else:
        delta = codes
    exact_blobs = {"lposes": _b64(scan_poses), "lcodes": _b64(delta)}
    meta.update(range_unit=unit, range_bits=8 * delta.dtype.itemsize)

    def page(every: int, exact: bool) -> tuple[str, dict[str, Any], np.ndarray]:
        scans, frame_blobs = _frame_blobs(rec.chunks, every)
        shown = np.where(ranges[scans] < mx, ranges[scans], -1.0).astype(np.float32)
        blobs = {**fixed, **frame_blobs, "frames": _b64(scans),
                 "scan_poses": _b64(scan_poses[scans].astype(np.float32)),
                 "scan_ranges": _b64(shown),
                 "beam_poses": _b64(np.zeros(0, np.float32)),
                 "beam_ranges": _b64(np.zeros(0, np.float32))}
        if exact:
            blobs.update(exact_blobs)
        # "every": scans per key frame, for the page's timeline (it plays real time).
        page_meta = dict(meta, every=max(1, round(n / len(scans))), exact=False,
                         laser_exact=exact, n_frames=len(scans),
                         scans_per_frame=round(n / len(scans), 1), cell_dtype="u32")
        return render_html({"meta": page_meta, "blobs": blobs}), page_meta, scans

    # The fewest snapshots per key frame that fit (a bisection: the size falls as they grow),
    # with the beams if one key frame fits beside them, else without.
    n_chunks = len(rec.chunks)
    for exact in (True, False):
        made = {}
        for every in (1, n_chunks):
            made[every] = page(every, exact)
            if len(made[every][0].encode("utf-8")) <= budget_bytes:
                break
        else:
            continue
        lo, hi = (0, 1) if 1 in made and len(made[1][0].encode("utf-8")) <= budget_bytes \
            else (1, n_chunks)  # hi fits, lo does not
        while hi - lo > 1:
            mid = (lo + hi) // 2
            made[mid] = page(mid, exact)
            if len(made[mid][0].encode("utf-8")) <= budget_bytes:
                hi = mid
            else:
                lo = mid
        every = hi
        html, page_meta, scans = made[every]
        break
    else:
        size = len(page(n_chunks, False)[0].encode("utf-8"))
        raise ReplayTooLarge(f"the replay needs {size / 1e6:.1f} MB even with one key frame and "
                             f"no beams; budget {budget_bytes / 1e6:.1f} MB")
    size = len(html.encode("utf-8"))
    if every > 1:
        warnings.warn(f"replay: {n} scans exceed the {budget_bytes / 1e6:.1f} MB budget; "
                      f"keeping {len(scans)} key frames, one every {n / len(scans):.0f} scans "
                      f"({size / 1e6:.2f} MB)", stacklevel=2)
    if not exact:
        warnings.warn("replay: the log's beams do not fit the budget beside one key frame; the "
                      "cell panel shows quantised masses only", stacklevel=2)
    return html, {"every": every, "exact": exact, "bytes": size, "n_frames": len(scans),
                  "frames": scans, "meta": page_meta}


def write_laser_html(path: Path, lm: LogMap, rec: ScanRecorder, *, name: str,
                     truth: np.ndarray, budget_bytes: int) -> dict[str, Any]:
    """Write :func:`build_laser_html`'s page to ``path`` atomically; returns its report."""
    from robosim.atomic import write_bytes_atomic

    html, info = build_laser_html(lm, rec, name=name, truth=truth, budget_bytes=budget_bytes)
    write_bytes_atomic(path, html.encode("utf-8"))
    return info

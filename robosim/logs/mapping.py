"""A recorded log mapped into an evidence grid (``robosim map LOG``).

Two passes over the log (memory bounded by the grid, not by the log): the first reads and checks
every line as a stream (a bad line is answered before any fusion) and finds the extent, the
second fuses the readings in order: those the first pass kept, when they fit in
:data:`KEEP_BYTES`, else read again as a stream. The grid covers the robot's poses and the
reach of every beam with a return (a return at ``r`` reaches ``r + eps`` along the beam's axis
and its two edges), plus :data:`MARGIN_CELLS` cells, its corner on a multiple of
:data:`ALIGN_M` (so that grids of any cell size dividing it, and the yardstick's fine grid,
share their cell edges). Beams with no return are clipped to that rectangle: what lies beyond
the last return is outside what the robot saw.

Sonar readings are fused by :meth:`~robosim.evidence.grid.EvidenceGrid.update` with the sonar
inverse model (``robosim.evidence.inverse_model``), its beam width and range limit the log's;
laser scans by :meth:`~robosim.evidence.grid.EvidenceGrid.update_scan` with the laser inverse
model (``robosim.evidence.laser_model``). The sensor models' options are the ``--set`` keys of
:class:`MapSettings` (``sonar.eps=0.1``, ``laser.free_mass=0.4``, ...).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from robosim.errors import LogError, UsageError
from robosim.evidence.base import DEFAULT_RULE
from robosim.evidence.grid import EvidenceGrid
from robosim.evidence.inverse_model import InverseModel
from robosim.logs.base import LASER, SONAR, Record, read_log

#: Cells of margin around the extent of the poses and returns.
MARGIN_CELLS = 2
#: The grid's lower-left corner lies on a multiple of this, metres.
ALIGN_M = 1.0
#: The first pass keeps the readings for the second while their arrays take at most this many
#: bytes (the Freiburg 079 log's take 14 MB); a longer log is read again instead.
KEEP_BYTES = 64 * 2**20

_Num = float


class _Settings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class SonarSettings(_Settings):
    """The sonar inverse model's options (``None``: the model's default, or the log's for the
    beam width and range limit)."""

    eps: _Num | None = Field(None, gt=0)  #: m, range error
    kappa: _Num | None = Field(None, gt=0, le=1)  #: mass cap
    variant: Literal["corrected", "literal"] | None = None
    angular_weighting: bool | None = None
    no_echo: Literal["paper", "discount", "ignore"] | None = None
    no_echo_discount: _Num | None = Field(None, ge=0, le=1)
    divergence: _Num | None = Field(None, gt=0, lt=180)  #: degrees, full beam (default: the log's)
    max_range: _Num | None = Field(None, gt=0)  #: m (default: the log's)


class LaserSettings(_Settings):
    """The laser inverse model's options (``None``: the model's default; ``max_range``: the
    log's laser limit)."""

    eps: _Num | None = Field(None, ge=0)  #: m, half width of the band around a return
    free_mass: _Num | None = Field(None, ge=0, le=1)
    occupied_mass: _Num | None = Field(None, ge=0, le=1)
    no_echo: Literal["empty", "discount", "ignore"] | None = None
    no_echo_discount: _Num | None = Field(None, ge=0, le=1)
    max_range: _Num | None = Field(None, gt=0)  #: m: returns at or beyond it count as none


class MapSettings(_Settings):
    """The ``--set`` keys of ``robosim map``: ``sonar.*`` and ``laser.*``."""

    sonar: SonarSettings = SonarSettings()
    laser: LaserSettings = LaserSettings()


def settings_from_sets(sets: Sequence[tuple[str, Any]]) -> MapSettings:
    """:class:`MapSettings` from ``--set`` pairs ``(key, value)``; :class:`UsageError` naming
    the ``--set`` and what is wrong."""
    data: dict[str, dict[str, Any]] = {}
    for key, value in sets:
        parts = key.split(".")
        where = f"--set {key}"
        if len(parts) != 2 or parts[0] not in ("sonar", "laser"):
            raise UsageError(f"{where}: robosim map takes the sensor models' keys, "
                             f"sonar.KEY or laser.KEY ({_known()})")
        data.setdefault(parts[0], {})[parts[1]] = value
    try:
        return MapSettings.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = f"not a key of the model ({_known()})"
        raise UsageError(f"--set {loc}: {msg}") from None


def _known() -> str:
    return "; ".join(f"{k}: {', '.join(m.model_fields)}" for k, m in
                     (("sonar", SonarSettings), ("laser", LaserSettings)))


# --- the first pass: checks and extent ----------------------------------------------------------


@dataclass
class LogSurvey:
    """What the first pass learnt of a log: counts, the time span (s), the path length of the
    poses (m), the extent of the poses and returns (m), and the sensors' beam widths and
    limits (one per kind; a log whose records of a kind disagree is refused)."""

    records: int = 0
    scans: dict[str, int] = field(default_factory=lambda: {LASER: 0, SONAR: 0})
    beams: dict[str, int] = field(default_factory=lambda: {LASER: 0, SONAR: 0})
    returns: int = 0
    t0_s: float = math.inf
    t1_s: float = -math.inf
    path_m: float = 0.0
    lo: np.ndarray = field(default_factory=lambda: np.full(2, math.inf))
    hi: np.ndarray = field(default_factory=lambda: np.full(2, -math.inf))
    divergence_rad: dict[str, float] = field(default_factory=dict)
    max_range_m: dict[str, float] = field(default_factory=dict)
    first_pose: tuple[float, float, float] | None = None
    #: The line of the first laser scan whose beam angles differ from the first scan's (a
    #: second laser, or a changed mount), or None: the grid takes either, a replay one laser.
    laser_angles_change_line: int | None = None
    _last: tuple[float, float] | None = None
    _laser_angles: np.ndarray | None = None

    def add_pose(self, x: float, y: float) -> None:
        lo, hi = self.lo, self.hi
        lo[0], lo[1] = min(lo[0], x), min(lo[1], y)
        hi[0], hi[1] = max(hi[0], x), max(hi[1], y)
        if self._last is not None:
            self.path_m += math.hypot(x - self._last[0], y - self._last[1])
        self._last = (x, y)

    def add_beams(self, poses: np.ndarray, reach_m: np.ndarray, half_rad: float) -> None:
        """Take in the sectors of beams from ``poses (n, 3)`` out to ``reach_m (n,)`` with half
        width ``half_rad``: the ends of their axes, padded by the widest chord from an axis's
        end to an edge's (2 reach sin(half / 2)), which holds each sector's far corners."""
        if not len(poses):
            return
        ex = poses[:, 0] + reach_m * np.cos(poses[:, 2])
        ey = poses[:, 1] + reach_m * np.sin(poses[:, 2])
        pad = 2.0 * float(reach_m.max()) * math.sin(0.5 * half_rad)
        lo, hi = self.lo, self.hi
        lo[0], lo[1] = min(lo[0], float(ex.min()) - pad), min(lo[1], float(ey.min()) - pad)
        hi[0], hi[1] = max(hi[0], float(ex.max()) + pad), max(hi[1], float(ey.max()) + pad)


def _limits(rec: Record, settings: MapSettings) -> tuple[float, float, float]:
    """(beam half width rad, range limit m, eps m) of a record under the settings."""
    if rec.kind == SONAR:
        s = settings.sonar
        div = math.radians(s.divergence) if s.divergence is not None else rec.divergence_rad
        mx = s.max_range if s.max_range is not None else rec.max_range_m
        return 0.5 * div, mx, s.eps if s.eps is not None else _default(InverseModel, "eps_m")
    mx = settings.laser.max_range if settings.laser.max_range is not None else rec.max_range_m
    eps = settings.laser.eps if settings.laser.eps is not None else _laser_default("eps_m")
    return 0.5 * rec.divergence_rad, mx, eps


def survey(records: Iterator[Record], settings: MapSettings) -> LogSurvey:
    """The first pass (see the module's docstring)."""
    sv = LogSurvey()
    for rec in records:
        sv.records += 1
        if sv.first_pose is None:
            sv.first_pose = rec.pose
        sv.t0_s, sv.t1_s = min(sv.t0_s, rec.time_s), max(sv.t1_s, rec.time_s)
        sv.add_pose(rec.pose[0], rec.pose[1])
        if rec.kind not in (LASER, SONAR):
            continue
        for name, table, v in (("beam width", sv.divergence_rad, rec.divergence_rad),
                               ("range limit", sv.max_range_m, rec.max_range_m)):
            if table.setdefault(rec.kind, v) != v:
                raise LogError(f"line {rec.line}: the {rec.kind}'s {name} changes within the "
                               f"log ({table[rec.kind]} then {v}); robosim maps one sensor "
                               "model per kind")
        if rec.kind == LASER and sv.laser_angles_change_line is None:
            angles = rec.mounts[:, 2]
            if sv._laser_angles is None:
                sv._laser_angles = np.array(angles, dtype=np.float64)
            elif not np.array_equal(angles, sv._laser_angles):
                sv.laser_angles_change_line = rec.line
        sv.scans[rec.kind] += 1
        sv.beams[rec.kind] += len(rec.ranges_m)
        half, mx, eps = _limits(rec, settings)
        ok = rec.ranges_m < mx
        sv.returns += int(np.count_nonzero(ok))
        if np.any(ok):
            sv.add_beams(rec.beam_poses()[ok], rec.ranges_m[ok] + eps, half)
    if sv.records == 0:
        raise LogError("the log holds no records (no poses, no readings)")
    if sv.scans[LASER] + sv.scans[SONAR] == 0:
        raise LogError("the log holds poses but no range readings to map")
    return sv


# --- the grid and the second pass ---------------------------------------------------------------


def grid_geometry(sv: LogSurvey, cell_size_m: float) -> tuple[float, float, float, float]:
    """``(x_min_m, y_min_m, width_m, height_m)`` of the grid of a surveyed log (see the
    module's docstring); :class:`~robosim.limits.LimitError` over ``ROBOSIM_MAX_GRID_CELLS``."""
    from robosim import limits

    cs = float(cell_size_m)
    pad = MARGIN_CELLS * cs
    x0 = math.floor((sv.lo[0] - pad) / ALIGN_M) * ALIGN_M
    y0 = math.floor((sv.lo[1] - pad) / ALIGN_M) * ALIGN_M
    nx = math.ceil((sv.hi[0] + pad - x0) / cs)
    ny = math.ceil((sv.hi[1] + pad - y0) / cs)
    limits.check(f"the log's grid ({nx} x {ny} cells of {cs} m) of", float(nx) * ny,
                 "ROBOSIM_MAX_GRID_CELLS", unit="cells", bytes_each=limits.GRID_BYTES_PER_CELL)
    return x0, y0, nx * cs, ny * cs


def _default(cls: type, name: str) -> Any:
    return next(f.default for f in fields(cls) if f.name == name)


def _laser_default(name: str) -> Any:
    from robosim.evidence import laser_model

    return _default(laser_model.LaserModel, name)


def sonar_model(sv: LogSurvey, settings: MapSettings) -> InverseModel:
    """The sonar inverse model of a log: the settings over the model's defaults, the beam width
    and range limit the log's unless set."""
    s = settings.sonar
    kw: dict[str, Any] = {k: v for k, v in (
        ("eps_m", s.eps), ("kappa", s.kappa), ("variant", s.variant),
        ("angular_weighting", s.angular_weighting), ("no_echo", s.no_echo),
        ("no_echo_discount", s.no_echo_discount)) if v is not None}
    kw["divergence_rad"] = (math.radians(s.divergence) if s.divergence is not None
                            else sv.divergence_rad.get(SONAR, InverseModel.divergence_rad))
    mx = s.max_range if s.max_range is not None else sv.max_range_m.get(SONAR, math.inf)
    if not math.isfinite(mx):
        raise UsageError("the log's sonars give no range limit; give --set sonar.max_range=M")
    kw["max_range_m"] = mx
    try:
        return InverseModel(**kw)
    except ValueError as exc:
        raise UsageError(f"--set sonar: {exc}") from None


def laser_model(settings: MapSettings):
    """The laser inverse model: the settings over the model's defaults."""
    from robosim.evidence.laser_model import LaserModel

    s = settings.laser
    kw = {k: v for k, v in (("eps_m", s.eps), ("free_mass", s.free_mass),
                            ("occupied_mass", s.occupied_mass), ("no_echo", s.no_echo),
                            ("no_echo_discount", s.no_echo_discount)) if v is not None}
    try:
        return LaserModel(**kw)
    except ValueError as exc:
        raise UsageError(f"--set laser: {exc}") from None


@dataclass
class LogMap:
    """A mapped log: its grid, the first pass's survey, and what the second pass did
    (``fusions``: cell fusions; ``seconds``: wall time of each pass)."""

    grid: EvidenceGrid
    survey: LogSurvey
    fmt: str
    fusions: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    laser: Any = None  # the laser model, when the log has laser scans
    settings: MapSettings = field(default_factory=MapSettings)

    @property
    def first_pose(self) -> tuple[float, float, float]:
        """The log's first pose (x m, y m, heading rad)."""
        assert self.survey.first_pose is not None
        return self.survey.first_pose

    def stats(self) -> dict[str, Any]:
        """The map's statistics, JSON-ready: the log's counts and extent, the grid, the
        decisions' counts, the cell fusions and the wall time."""
        from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN

        g, sv = self.grid, self.survey
        dec = np.asarray(g.decisions())
        ny, nx = g.shape
        return {
            "format": self.fmt, "rule": g.rule, "cell_size_m": g.cell_size_m,
            "records": sv.records, "scans": dict(sv.scans), "beams": dict(sv.beams),
            "returns": sv.returns, "duration_s": round(sv.t1_s - sv.t0_s, 3),
            "path_length_m": round(sv.path_m, 3),
            "grid": {"nx": nx, "ny": ny, "x_min_m": g.x_min_m, "y_min_m": g.y_min_m},
            "cells": {"empty": int(np.count_nonzero(dec == EMPTY)),
                      "obstacle": int(np.count_nonzero(dec == OBSTACLE)),
                      "unknown": int(np.count_nonzero(dec == UNKNOWN))},
            "fusions": self.fusions,
            "seconds": {k: round(v, 3) for k, v in self.seconds.items()},
        }


def map_log(path: Path, *, fmt: str = "auto", rule: str = DEFAULT_RULE, cell_size_m: float,
            settings: MapSettings | None = None, track_conflict: bool = False,
            on_record: Callable[[Record, EvidenceGrid], None] | None = None,
            transform: Callable[[Iterator[Record]], Iterator[Record]] | None = None,
            geometry: tuple[float, float, float, float] | None = None,
            on_survey: Callable[[LogSurvey], None] | None = None) -> LogMap:
    """Map the log at ``path`` (format ``fmt``, a name of ``LOG_FORMATS`` or ``"auto"``) with
    the fusion rule ``rule`` at ``cell_size_m`` (m); ``on_record(record, grid)`` after each
    reading is fused (e.g. to record a replay). ``transform``: what the records pass through
    on each reading of the log (e.g. poses with drift added, ``robosim.logs.drift``);
    ``geometry``: the grid's ``(x_min_m, y_min_m, width_m, height_m)`` instead of the log's
    extent (:func:`grid_geometry`), e.g. another map's, to compare them cell by cell;
    ``on_survey(survey)``: called with the first pass's :class:`LogSurvey` before any fusion
    (e.g. to size a replay's recording by the count of scans)."""
    from robosim.logs.base import LOG_FORMATS, detect_format

    settings = settings or MapSettings()
    path = Path(path)
    name = detect_format(path) if fmt == "auto" else LOG_FORMATS.canonical(fmt)

    def read() -> Iterator[Record]:
        records = read_log(path, fmt=name)
        return records if transform is None else transform(records)
    t = time.perf_counter()
    kept: list[Record] | None = []

    def keep(records: Iterator[Record]) -> Iterator[Record]:
        # Reading the log twice costs as much as fusing a laser log: the readings are kept
        # from the first pass while they fit in KEEP_BYTES, shared mounting arrays counted once.
        nonlocal kept
        held, seen = 0, set()
        for rec in records:
            if kept is not None and rec.kind in (LASER, SONAR):
                held += rec.ranges_m.nbytes
                if id(rec.mounts) not in seen:
                    seen.add(id(rec.mounts))
                    held += rec.mounts.nbytes
                if held > KEEP_BYTES:
                    kept = None
                else:
                    kept.append(rec)
            yield rec

    sv = survey(keep(read()), settings)
    t_survey = time.perf_counter() - t
    if on_survey is not None:
        on_survey(sv)
    x0, y0, w, h = grid_geometry(sv, cell_size_m) if geometry is None else geometry
    smodel = sonar_model(sv, settings) if sv.scans[SONAR] else None
    lmodel = laser_model(settings) if sv.scans[LASER] else None
    grid = EvidenceGrid(width_m=w, height_m=h, x_min_m=x0, y_min_m=y0, cell_size_m=cell_size_m,
                        rule=rule, model=smodel, track_conflict=track_conflict)
    if lmodel is not None and not hasattr(grid, "update_scan"):
        raise UsageError("this log holds laser scans, and this robosim has no laser inverse "
                         "model (EvidenceGrid.update_scan)")
    t = time.perf_counter()
    fusions = 0
    for rec in (kept if kept is not None else read()):
        if rec.kind == SONAR:
            fusions += grid.update(rec.beam_poses(), rec.ranges_m)
        elif rec.kind == LASER:
            mx = (settings.laser.max_range if settings.laser.max_range is not None
                  else rec.max_range_m)
            # The scan's origin with the robot's heading; beams relative to it.
            pose = scan_origin(rec)
            fusions += grid.update_scan(pose, rec.mounts[:, 2], rec.ranges_m, model=lmodel,
                                        max_range_m=within_grid(grid, pose, rec.ranges_m, mx))
        else:
            continue
        if on_record is not None:
            on_record(rec, grid)
    return LogMap(grid=grid, survey=sv, fmt=name, fusions=fusions, laser=lmodel,
                  settings=settings,
                  seconds={"check": t_survey, "fuse": time.perf_counter() - t})


def scan_origin(rec: Record) -> tuple[float, float, float]:
    """A laser record's origin (x m, y m) in the world and the robot's heading (rad): the first
    beam's origin, by the arithmetic of :meth:`Record.beam_poses` (the same floats), without
    the other beams'."""
    x, y, th = rec.pose
    c, s = math.cos(th), math.sin(th)
    m = rec.mounts[0]
    mx, my = float(m[0]), float(m[1])
    return x + c * mx - s * my, y + s * mx + c * my, th


def within_grid(grid: EvidenceGrid, origin: tuple[float, float, float], ranges_m: np.ndarray,
                max_range_m: float) -> float:
    """The range limit of a scan from ``origin`` with ``ranges_m`` clipped to the grid: the
    larger of the distance to the grid's farthest corner and the scan's farthest return, plus a
    cell, when below ``max_range_m`` (m).

    The same map, bit for bit, in less time: a beam with no return is walked out to the limit,
    80 m for a SICK LMS, and a step outside the grid fuses nothing. Every point of the grid
    lies within that distance of the origin (the farthest point of a rectangle from any point
    is a corner), so the walk crosses the same cells by the same arithmetic (its crossings do
    not depend on where it stops), and every return stays below the limit, a return."""
    ny, nx = grid.shape
    cs = grid.cell_size_m
    x0, y0 = grid.x_min_m, grid.y_min_m
    ox, oy = origin[0], origin[1]
    far = math.hypot(max(ox - x0, x0 + nx * cs - ox), max(oy - y0, y0 + ny * cs - oy))
    returns = ranges_m[ranges_m < max_range_m]
    if len(returns):
        far = max(far, float(returns.max()))
    return min(max_range_m, far + cs)


def map_picture(grid: EvidenceGrid, *, path_xy: np.ndarray | None = None,
                max_px: int = 1600) -> np.ndarray:
    """The grid as an RGB image ``(H, W, 3)`` uint8, +y up: each cell the blend of its masses
    (white empty, dark red obstacle, grey unknown; ``robosim.viz.colours``), cells enlarged by
    the largest whole factor that keeps the longer side within ``max_px``; ``path_xy (n, 2)``:
    the robot's path (m), drawn in green."""
    from robosim.viz.colours import mass_colors

    ny, nx = grid.shape
    k = max(1, max_px // max(nx, ny))
    img = mass_colors(grid.masses)[::-1]
    if path_xy is not None and len(path_xy):
        r, c = grid.cell_of(path_xy[:, 0], path_xy[:, 1])
        ok = grid.inside(r, c)
        img = img.copy()
        img[ny - 1 - r[ok], c[ok]] = (0, 160, 0)
    return np.ascontiguousarray(np.repeat(np.repeat(img, k, axis=0), k, axis=1))


def write_png(path: Path, image: np.ndarray) -> None:
    """Write ``image`` (H, W, 3) uint8 to ``path`` atomically."""
    from robosim.viz.writers import PngWriter

    with PngWriter(path) as w:
        w.write(image)


def log_path(path: Path, *, fmt: str = "auto") -> np.ndarray:
    """The robot's positions ``(n, 2)`` (m) at each reading of the log, for pictures."""
    pts = [rec.pose[:2] for rec in read_log(path, fmt=fmt) if rec.kind in (LASER, SONAR)]
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)

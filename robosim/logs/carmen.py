"""CARMEN log files (``.log``, ``.log.gz``; Radish's laser logs are in this format).

One message per line, ``NAME fields... ipc_timestamp ipc_hostname logger_timestamp``; ``#`` starts
a comment. The messages read, as CARMEN's logger writes them:

- ``FLASER n r_1 .. r_n x y theta odom_x odom_y odom_theta`` (and ``RLASER``, the rear laser):
  ``n`` ranges (m) spread from the robot's right (-90 degrees) to its left, at CARMEN's spacing
  for ``n`` (180 beams: 1 degree, 360: 0.5 degree; :data:`FLASER_FOV_DEG`); ``x y theta`` the
  robot's pose (m, rad; a corrected log holds the SLAM trajectory there). The laser sits
  ``robot_frontlaser_offset`` metres ahead of the robot's centre (``robot_rearlaser_offset``
  behind it, facing back for ``RLASER``), from ``PARAM`` lines, 0 if absent.
- ``ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r_1..r_n
  n_rem rem_1..rem_nrem laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv
  forward_safety side_safety turn_axis``: the beams from ``start_angle`` at ``resolution``
  (rad), the laser's own pose given (its offset from the robot's derived from the two poses).
- ``SONAR cone_angle n r_1..r_n [x y theta]*n``: a ring of ``n`` sonars of beam width
  ``cone_angle`` (rad) at their mountings (robot frame); the pose is the last ``ODOM``'s.
- ``ODOM x y theta tv rv accel``; ``PARAM name value``.
- skipped: the other messages CARMEN defines (:data:`SKIPPED`, e.g. ``NEFF``, ``SYNC``,
  ``TRUEPOS``). A name outside both sets is refused: it may carry readings this reader would
  silently drop.

A laser range at or beyond the laser's limit (``robot_front_laser_max``/``robot_rear_laser_max``,
else :data:`LASER_MAX_M`) is a beam with no return (``inf``): a SICK LMS reports its maximum
code, 81.83 or 81.91 m, when nothing returned. Bad input (a wrong count of fields, a field that
is not a finite number, a count of beams with no known spacing, a truncated gzip) is a
:class:`~robosim.errors.LogError` naming the file, the line and the field.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from robosim.errors import LogError
from robosim.logs.base import (
    LASER,
    ODOM,
    SONAR,
    LogFormat,
    Record,
    count,
    number,
    numbers,
    text_lines,
)

#: CARMEN's field of view, degrees, of an ``FLASER``/``RLASER`` with n beams
#: (``carmen_laser_get_fov``: for 180 and 360 beams the last beam is left out); the beams run
#: from -90 degrees at ``fov / (n - 1)`` apart.
FLASER_FOV_DEG = {180: 179.0, 181: 180.0, 360: 179.5, 361: 180.0}

#: The laser's range limit when the log's PARAM lines do not give it, metres: the SICK LMS's
#: 80 m mode (it reports 81.83 or 81.91 m for no return).
LASER_MAX_M = 80.0

#: The divergence of a laser beam as a reading carries it (a SICK LMS's spot: about 0.25 degree);
#: the laser's inverse model treats a beam as its ray.
LASER_DIVERGENCE_RAD = math.radians(0.25)

#: The messages CARMEN defines that hold nothing to map, read and skipped.
SKIPPED = frozenset({
    "SYNC", "NEFF", "TRUEPOS", "RAWLASER1", "RAWLASER2", "RAWLASER3", "RAWLASER4",
    "ROBOTLASER2", "ROBOTLASER3", "ROBOTLASER4", "REMISSIONLASER1", "REMISSIONLASER2",
    "BUMPER", "SCANMARK", "IMU", "NMEAGGA", "NMEARMC", "GPSNMEA", "VECTORMOVE",
    "ROBOTVELOCITY", "FOLLOWTRAJECTORY", "BASEVELOCITY", "POSITIONLASER", "LOCALIZEPOS",
    "ARM", "PANTILT", "TIMESTAMP",
})
READ = frozenset({"FLASER", "RLASER", "ROBOTLASER1", "SONAR", "ODOM", "PARAM"})

#: The fields after a message's own: ipc_timestamp ipc_hostname logger_timestamp.
_TAIL = 3


def _flaser_bearings(n: int, where: str) -> np.ndarray:
    if n in _BEARINGS:
        return _BEARINGS[n]
    fov = FLASER_FOV_DEG.get(n)
    if fov is None:
        raise LogError(f"{where}: number of beams {n}: CARMEN gives no spacing for it (known: "
                       f"{', '.join(map(str, sorted(FLASER_FOV_DEG)))}); use ROBOTLASER1")
    step = math.radians(fov) / (n - 1)
    b = -0.5 * math.pi + step * np.arange(n)
    b.setflags(write=False)
    _BEARINGS[n] = b
    return b


#: The bearings of each FLASER beam count, made once (read only).
_BEARINGS: dict[int, np.ndarray] = {}


def _expect(tok: list[str], n_fields: int, where: str, form: str) -> None:
    if len(tok) != n_fields:
        raise LogError(f"{where}: {tok[0]}: expected {n_fields} fields ({form}), got {len(tok)}")


def _time(tok: list[str], where: str) -> float:
    return number(tok[-_TAIL], where=where, what="ipc_timestamp")


def _pose(tok: list[str], i: int, where: str, what: str) -> tuple[float, float, float]:
    try:  # the common case in one go; any doubt goes to the checks that name the field
        x, y, th = float(tok[i]), float(tok[i + 1]), float(tok[i + 2])
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(th):
            return x, y, th
    except ValueError:
        pass
    return (number(tok[i], where=where, what=f"{what} x"),
            number(tok[i + 1], where=where, what=f"{what} y"),
            number(tok[i + 2], where=where, what=f"{what} theta"))


def _ranges(tok: list[str], i: int, n: int, limit_m: float, where: str) -> np.ndarray:
    r = numbers(tok[i:i + n], where=where, what="range")
    bad = np.nonzero(r <= 0.0)[0]
    if len(bad):
        raise LogError(f"{where}: range {bad[0] + 1}: must be > 0 m, got {r[bad[0]]}")
    r[r >= limit_m] = math.inf
    return r


def _laser_mounts(bearings: np.ndarray, offset: tuple[float, float, float],
                  cache: dict | None = None) -> np.ndarray:
    """The beams' mountings ``(n, 3)`` of a laser at ``offset`` (robot frame); with ``cache``,
    one read-only array per (bearings, offset), shared by the records (a log's scans mostly
    repeat them)."""
    key = (id(bearings), offset)
    if cache is not None and key in cache:
        return cache[key]
    m = np.empty((len(bearings), 3))
    m[:, 0], m[:, 1] = offset[0], offset[1]
    m[:, 2] = offset[2] + bearings
    if cache is not None:
        m.setflags(write=False)
        cache[key] = m
    return m


#: The empty beam arrays of every ODOM record, shared (read only): a log holds ten times more
#: ODOM lines than scans, and two new arrays per line were a tenth of the time to read one.
_NO_MOUNTS = np.zeros((0, 3))
_NO_RANGES = np.zeros(0)
_NO_MOUNTS.setflags(write=False)
_NO_RANGES.setflags(write=False)


def read_carmen(path: Path) -> Iterator[Record]:
    """The records of the CARMEN log at ``path``, in order (see the module's docstring)."""
    path = Path(path)
    name_of_path = str(path)
    params: dict[str, str] = {}
    mounts_cache: dict = {}
    last_odom: tuple[float, float, float] | None = None
    for n, raw in text_lines(path):
        tok = raw.split()
        if not tok or tok[0].startswith("#"):
            continue
        where = f"{name_of_path}:{n}"
        name = tok[0]
        if name in SKIPPED:
            continue
        if name not in READ:
            raise LogError(f"{where}: unknown message {name!r} (robosim reads "
                           f"{', '.join(sorted(READ))} and skips the others CARMEN defines)")
        if name == "PARAM":
            if len(tok) < 3:
                raise LogError(f"{where}: PARAM: expected a name and a value, got "
                               f"{len(tok) - 1} fields")
            params[tok[1]] = tok[2]
            continue
        if name == "ODOM":
            _expect(tok, 7 + _TAIL, where, "x y theta tv rv accel + 3")
            last_odom = _pose(tok, 1, where, "pose")
            yield Record(time_s=_time(tok, where), pose=last_odom, kind=ODOM,
                         mounts=_NO_MOUNTS, ranges_m=_NO_RANGES, line=n)
            continue
        if len(tok) < 3:
            raise LogError(f"{where}: {name}: expected its count of readings, got no fields")
        if name in ("FLASER", "RLASER"):
            k = count(tok[1], where=where, what="num_readings")
            _expect(tok, 2 + k + 6 + _TAIL, where, f"num_readings, {k} ranges, 6 pose fields + 3")
            front = name == "FLASER"
            side = "front" if front else "rear"
            limit = _param_m(params, f"robot_{side}_laser_max", LASER_MAX_M, where)
            off = _param_m(params, f"robot_{side}laser_offset", 0.0, where)
            offset = (off, 0.0, 0.0) if front else (-off, 0.0, math.pi)
            yield Record(
                time_s=_time(tok, where), pose=_pose(tok, 2 + k, where, "pose"), kind=LASER,
                mounts=_laser_mounts(_flaser_bearings(k, where), offset, mounts_cache),
                ranges_m=_ranges(tok, 2, k, limit, where),
                divergence_rad=LASER_DIVERGENCE_RAD, max_range_m=limit, line=n)
        elif name == "ROBOTLASER1":
            yield _robotlaser(tok, where, n)
        else:  # SONAR
            cone = number(tok[1], where=where, what="cone_angle")
            k = count(tok[2], where=where, what="num_sonars")
            _expect(tok, 3 + 4 * k + _TAIL, where, f"cone_angle, num_sonars, {k} ranges, "
                                                   f"{k} offsets x y theta + 3")
            if last_odom is None:
                raise LogError(f"{where}: SONAR before any ODOM: its pose is unknown")
            if not 0.0 < cone < math.pi:
                raise LogError(f"{where}: cone_angle: expected radians in (0, pi), got {cone}")
            mounts = numbers(tok[3 + k:3 + 4 * k], where=where, what="sonar offset field")
            limit = _param_m(params, "robot_sonar_max", math.inf, where)
            yield Record(time_s=_time(tok, where), pose=last_odom, kind=SONAR,
                         mounts=mounts.reshape(k, 3), ranges_m=_ranges(tok, 3, k, limit, where),
                         divergence_rad=cone, max_range_m=limit, line=n)


def _param_m(params: dict[str, str], key: str, default: float, where: str) -> float:
    if key not in params:
        return default
    v = number(params[key], where=f"{where} (PARAM {key})", what="value")
    if key.endswith("_max") and not v > 0.0:
        raise LogError(f"{where} (PARAM {key}): a range limit must be > 0 m, got {v}")
    return v


def _robotlaser(tok: list[str], where: str, line: int) -> Record:
    head = 9  # name, type, start_angle, fov, resolution, max_range, accuracy, mode, n
    k = count(tok[8], where=where, what="num_readings")
    if len(tok) < head + k + 1:
        raise LogError(f"{where}: ROBOTLASER1: expected {k} ranges and num_remissions, got "
                       f"{len(tok)} fields")
    k_rem = count(tok[head + k], where=where, what="num_remissions")
    _expect(tok, head + k + 1 + k_rem + 11 + _TAIL, where,
            f"8 settings, num_readings, {k} ranges, num_remissions, {k_rem} remissions, "
            "6 pose fields, 5 velocity fields + 3")
    start = number(tok[2], where=where, what="start_angle")
    res = number(tok[4], where=where, what="angular_resolution")
    limit = number(tok[5], where=where, what="maximum_range")
    if not limit > 0.0:
        raise LogError(f"{where}: maximum_range: must be > 0 m, got {limit}")
    i = head + k + 1 + k_rem
    laser = _pose(tok, i, where, "laser_pose")
    robot = _pose(tok, i + 3, where, "robot_pose")
    # The laser's pose in the robot's frame: the robot's pose undone from the laser's.
    c, s = math.cos(robot[2]), math.sin(robot[2])
    dx, dy = laser[0] - robot[0], laser[1] - robot[1]
    offset = (c * dx + s * dy, -s * dx + c * dy, laser[2] - robot[2])
    bearings = start + res * np.arange(k)
    return Record(time_s=_time(tok, where), pose=robot, kind=LASER,
                  mounts=_laser_mounts(bearings, offset),
                  ranges_m=_ranges(tok, head, k, limit, where),
                  divergence_rad=LASER_DIVERGENCE_RAD, max_range_m=limit, line=line)


def _matches(path: Path) -> bool:
    name = path.name.lower()
    return path.is_file() and (name.endswith(".log") or name.endswith(".log.gz"))


CARMEN = LogFormat(name="carmen", summary="CARMEN log (.log, .log.gz): FLASER, RLASER, "
                   "ROBOTLASER1, SONAR, ODOM, PARAM", read=read_carmen, matches=_matches)

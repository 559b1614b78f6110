"""The eight-sonar log of Udacity's occupancy-grid lesson
(``RoboND-OccupancyGridMappingAlgorithm``).

Two text files side by side, read line by line together: ``measurement.txt``, lines
``t_ms z_1 .. z_8`` (ranges in millimetres), and ``poses.txt``, lines ``t_ms x_mm y_mm theta``
(theta in tenths of a degree), the same times on the same lines. The log is named by its folder
or by either file. As the data set's README states: the sensors' bearings, in index order,
:data:`BEARINGS_DEG` (index 0 the right-hand sensor), a beam width of :data:`DIVERGENCE_DEG`, no
mounting offsets (each sonar at the robot's centre), and a reading of :data:`NO_ECHO_MM` or more
is no echo (``inf``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from robosim.errors import LogError
from robosim.logs.base import SONAR, LogFormat, Record, numbers, text_lines

#: The sonars' bearings from the robot's heading, degrees, in the file's column order.
BEARINGS_DEG = (-90.0, -37.5, -22.5, -7.5, 7.5, 22.5, 37.5, 90.0)
#: The full width of each sonar's beam, degrees.
DIVERGENCE_DEG = 20.0
#: Readings at or above this are no echo, millimetres (the sonars report up to 5110).
NO_ECHO_MM = 5000.0
MEASUREMENTS, POSES = "measurement.txt", "poses.txt"


def _files(path: Path) -> tuple[Path, Path]:
    folder = path if path.is_dir() else path.parent
    meas, poses = folder / MEASUREMENTS, folder / POSES
    for f in (meas, poses):
        if not f.is_file():
            raise LogError(f"{path}: the eight-sonar log needs {f.name} in {folder}")
    return meas, poses


def read_sonar8(path: Path) -> Iterator[Record]:
    """The readings of the eight-sonar log at ``path`` (its folder or either file), in order."""
    meas, poses = _files(Path(path))
    mounts = np.zeros((len(BEARINGS_DEG), 3))
    mounts[:, 2] = np.radians(BEARINGS_DEG)
    max_range_m = NO_ECHO_MM / 1000.0
    pose_lines = text_lines(poses)
    for n, raw in text_lines(meas):
        m_tok = raw.split()
        p = next(pose_lines, None)
        if p is None:
            raise LogError(f"{poses}: ends at line {n - 1}, {meas.name} goes on (line {n})")
        p_tok = p[1].split()
        if not m_tok and not p_tok:
            continue
        where_m, where_p = f"{meas}:{n}", f"{poses}:{n}"
        if len(m_tok) != 1 + len(BEARINGS_DEG):
            raise LogError(f"{where_m}: expected {1 + len(BEARINGS_DEG)} fields (t_ms and "
                           f"{len(BEARINGS_DEG)} ranges in mm), got {len(m_tok)}")
        if len(p_tok) != 4:
            raise LogError(f"{where_p}: expected 4 fields (t_ms x_mm y_mm theta), got "
                           f"{len(p_tok)}")
        t = numbers(m_tok[:1], where=where_m, what="t_ms")[0]
        z = numbers(m_tok[1:], where=where_m, what="range")
        pv = numbers(p_tok, where=where_p, what="field")
        if pv[0] != t:
            raise LogError(f"{where_p}: t_ms {p_tok[0]} differs from {meas.name}'s {m_tok[0]}")
        bad = np.nonzero(z <= 0.0)[0]
        if len(bad):
            raise LogError(f"{where_m}: range {bad[0] + 1}: must be > 0 mm, got "
                           f"{m_tok[1 + bad[0]]}")
        ranges = np.where(z >= NO_ECHO_MM, math.inf, z / 1000.0)
        pose = (float(pv[1]) / 1000.0, float(pv[2]) / 1000.0, math.radians(pv[3] / 10.0))
        yield Record(time_s=t / 1000.0, pose=pose, kind=SONAR, mounts=mounts, ranges_m=ranges,
                     divergence_rad=math.radians(DIVERGENCE_DEG), max_range_m=max_range_m,
                     line=n)
    extra = next(pose_lines, None)
    if extra is not None and extra[1].strip():
        raise LogError(f"{poses}:{extra[0]}: {meas.name} ended before this line")


def _matches(path: Path) -> bool:
    folder = path if path.is_dir() else path.parent
    named = path.is_dir() or path.name in (MEASUREMENTS, POSES)
    return named and (folder / MEASUREMENTS).is_file() and (folder / POSES).is_file()


UDACITY8 = LogFormat(name="udacity8", summary="Udacity's eight-sonar log (measurement.txt and "
                     "poses.txt: mm, tenths of a degree)", read=read_sonar8, matches=_matches)

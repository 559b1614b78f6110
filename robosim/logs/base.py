"""The contract of a recorded robot log: a stream of readings with poses, and the formats' registry.

A reader turns a log file into an iterator of :class:`Record` (one per line or message that
carries a pose), in the file's order, reading the file as a stream: nothing but the current
record is held, so that a log of any length maps in memory bounded by the grid. Each format is a
:class:`LogFormat` in :data:`LOG_FORMATS`, registered as a ``"module:attr"`` entry point as the
other registries are (:mod:`robosim.registry`); :func:`detect_format` picks one by the path.

Frames and units: the log's world frame (x, y in metres, heading in radians, counter-clockwise
from +x); a sensor's mounting in the robot's frame (x forward, y left). Ranges in metres,
``inf`` where the sensor reported no return.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robosim.errors import LogError
from robosim.registry import Registry

#: Record kinds: a laser scan (narrow beams from one origin), a ring of sonars (wide beams, each
#: with its own mounting), an odometry pose with no reading.
LASER, SONAR, ODOM = "laser", "sonar", "odom"
KINDS = (LASER, SONAR, ODOM)


@dataclass(frozen=True)
class Record:
    """One reading of a log (or, for :data:`ODOM`, one pose with no reading).

    ``time_s``: the log's clock, seconds; ``pose``: the robot's pose (x m, y m, heading rad) in
    the log's frame when it read; ``mounts (n, 3)``: each beam's origin (x, y, metres) and axis
    (radians) in the robot's frame; ``ranges_m (n,)``: the ranges, ``inf`` = no return;
    ``divergence_rad``: the full width of a beam; ``max_range_m``: the sensor's limit, at or
    beyond which a reading counts as no return; ``line``: the record's line in the file.
    """

    time_s: float
    pose: tuple[float, float, float]
    kind: str
    mounts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    ranges_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    divergence_rad: float = 0.0
    max_range_m: float = math.inf
    line: int = 0

    def beam_poses(self) -> np.ndarray:
        """Each beam's world pose ``(n, 3)``: origin (x, y, metres) and axis (radians)."""
        x, y, th = self.pose
        c, s = math.cos(th), math.sin(th)
        m = self.mounts
        out = np.empty((len(m), 3))
        out[:, 0] = x + c * m[:, 0] - s * m[:, 1]
        out[:, 1] = y + s * m[:, 0] + c * m[:, 1]
        out[:, 2] = th + m[:, 2]
        return out


@dataclass(frozen=True)
class LogFormat:
    """A log format: its ``name``, a one-line ``summary``, ``read(path)`` (an iterator of
    :class:`Record`, :class:`~robosim.errors.LogError` on bad input) and ``matches(path)``
    (whether the path looks like this format, for ``--format auto``)."""

    name: str
    summary: str
    read: Callable[[Path], Iterator[Record]]
    matches: Callable[[Path], bool]


#: The log formats by name: entry points resolved on first use.
LOG_FORMATS: Registry[LogFormat] = Registry("log format")
LOG_FORMATS.register("carmen", "robosim.logs.carmen:CARMEN")
LOG_FORMATS.register("udacity8", "robosim.logs.sonar8:UDACITY8")
LOG_FORMATS.register("ros2", "robosim.logs.ros2:ROS2")


def detect_format(path: Path) -> str:
    """The name of the first registered format whose ``matches`` accepts ``path``;
    :class:`LogError` naming the path and the formats if none does."""
    if not Path(path).exists():
        raise LogError(f"{path}: no such file or folder")
    for name in LOG_FORMATS.names():
        if LOG_FORMATS.get(name).matches(path):
            return name
    raise LogError(f"{path}: not a log robosim knows by its name; give --format "
                   f"({', '.join(LOG_FORMATS.names())})")


def read_log(path: Path, *, fmt: str = "auto") -> Iterator[Record]:
    """The records of the log at ``path`` in the format ``fmt`` (a name of
    :data:`LOG_FORMATS`, or ``"auto"``: :func:`detect_format`)."""
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file or folder")
    name = detect_format(path) if fmt == "auto" else LOG_FORMATS.canonical(fmt)
    return LOG_FORMATS.get(name).read(path)


def number(text: str, *, where: str, what: str) -> float:
    """``text`` as a finite float; :class:`LogError` ``"<where>: <what>: ..."`` if it is not one
    (NaN and infinities included: a pose or range must be a number)."""
    try:
        v = float(text)
    except ValueError:
        raise LogError(f"{where}: {what}: expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise LogError(f"{where}: {what}: expected a finite number, got {text!r}")
    return v


def count(text: str, *, where: str, what: str) -> int:
    """``text`` as a count >= 0; :class:`LogError` if it is not one."""
    try:
        v = int(text)
    except ValueError:
        raise LogError(f"{where}: {what}: expected a whole count, got {text!r}") from None
    if v < 0:
        raise LogError(f"{where}: {what}: expected a count >= 0, got {v}")
    return v


def numbers(tokens: list[str], *, where: str, what: str) -> np.ndarray:
    """The tokens as a float64 array of finite numbers; :class:`LogError` naming the first bad
    one (by its index in ``what``, 1-based) otherwise."""
    try:
        arr = np.array(tokens, dtype=np.float64)
    except ValueError:
        arr = None
    if arr is None or not np.all(np.isfinite(arr)):
        for k, t in enumerate(tokens):
            number(t, where=where, what=f"{what} {k + 1}")
    assert arr is not None
    return arr


def text_lines(path: Path) -> Iterator[tuple[int, str]]:
    """``(line number, line)`` of a text file, 1-based, read as a stream; a ``.gz`` file is
    decompressed as it is read (never loaded whole). A truncated or corrupt gzip stream, bytes
    that are not text, or an unreadable file: :class:`LogError` naming the file and the line
    reached."""
    import gzip
    import zlib

    path = Path(path)
    gz = path.suffix == ".gz"
    n = 0
    try:
        opener = gzip.open if gz else open
        with opener(path, "rt", encoding="utf-8", newline=None) as f:
            for n, line in enumerate(f, start=1):
                yield n, line
    except (EOFError, gzip.BadGzipFile, zlib.error) as exc:
        raise LogError(f"{path}:{n + 1}: the gzip stream is truncated or corrupt ({exc})"
                       ) from None
    except UnicodeDecodeError as exc:
        raise LogError(f"{path}:{n + 1}: not text (byte {exc.object[exc.start]:#04x} is not "
                       "UTF-8)") from None
    except IsADirectoryError:
        raise LogError(f"{path}: is a folder, expected a log file") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot be read ({exc.strerror or exc})") from None

"""The sizes robosim allows, checked before anything is allocated, each with the environment
variable that raises it. A message states the estimate, the limit and how to raise it, and
points to ``robosim limits``, which prints :data:`LIMITS` with the values in force
(:func:`limits_table`): what an installed user has at hand.

The coordinates and lengths a world may give are bounded too, by :data:`MAX_COORD_M` (fixed:
float precision); the frames of one recording by ``ROBOSIM_MAX_FRAMES``
(:mod:`robosim.outputs`).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
import re
import stat
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

from robosim.errors import RobosimError

#: Bytes the grid and a planner hold per cell (masses 3 x 8, decisions 1, the planner's cost,
#: distance and flags ~40): what the memory estimate in messages uses.
GRID_BYTES_PER_CELL = 64
#: The largest coordinate or length a world may give, metres: beyond it float64 steps exceed a
#: micrometre and the geometry's arithmetic overflows or divides by zero.
MAX_COORD_M = 1e7
#: The smallest cell of any raster robosim builds (a grid, a map's placement, a ROS map's
#: resolution), metres: below a micrometre a coordinate of the arena's size no longer resolves
#: the cell in float64, and the cell counts and areas over- or underflow.
MIN_CELL_M = 1e-6


class Limit(NamedTuple):
    """One limit: its environment variable, its default, what it counts (``unit``: ``"bytes"``
    is shown as KiB, MiB, ...)."""

    variable: str
    default: int
    what: str
    unit: str


#: Every limit, in the order ``robosim limits`` prints them: the one table of defaults.
LIMITS: tuple[Limit, ...] = (
    Limit("ROBOSIM_MAX_GRID_CELLS", 25_000_000, "grid cells (arena / cell size, squared)",
          "cells"),
    Limit("ROBOSIM_MAX_ECHO_STEPS", 30_000, "echo memory steps (3 s / limits.dt)", "steps"),
    Limit("ROBOSIM_MAX_WALLS", 2_000_000, "wall capsules (points, arc chords, posts)",
          "capsules"),
    Limit("ROBOSIM_MAX_MAP_PIXELS", 50_000_000, "map pixels (rows x columns)", "pixels"),
    Limit("ROBOSIM_MAX_FILE_BYTES", 64 * 2**20, "a file read (world, map, image, npz)", "bytes"),
    Limit("ROBOSIM_MAX_UNPACKED_BYTES", 2**30, "an npz's arrays unpacked", "bytes"),
    Limit("ROBOSIM_MAX_YAML_NODES", 1_000_000, "YAML values after alias expansion", "values"),
    Limit("ROBOSIM_MAX_YAML_DEPTH", 64, "YAML nesting depth", "levels"),
    Limit("ROBOSIM_MAX_STAGE_TOKENS", 500_000,
          "tokens of a Stage world, its includes spliced in", "tokens"),
    Limit("ROBOSIM_MAX_STAGE_MODELS", 100_000,
          "models of a Stage world, its defines expanded", "models"),
    Limit("ROBOSIM_MAX_RAYS", 100_000, "rays of one sonar ring cast (sonars x rays per beam)",
          "rays"),
    Limit("ROBOSIM_MAX_JOBS", 1_000_000,
          "jobs of a command (a range counted from its two ends)", "jobs"),
    Limit("ROBOSIM_MAX_FRAMES", 100_000, "frames of one recording", "frames"),
    Limit("ROBOSIM_MAX_GLOB_ENTRIES", 100_000,
          "folder entries a sweep spec's world pattern may visit", "entries"),
    Limit("ROBOSIM_MAX_TRACE_READINGS", 100_000, "readings of a trace loaded (replay)",
          "readings"),
)
_DEFAULTS: dict[str, int] = {lim.variable: lim.default for lim in LIMITS}


#: Set to 1 to let a world read files outside its folder (the confinement rule of
#: :mod:`robosim.world.confine`; shown by ``robosim limits``).
ALLOW_MAP_OUTSIDE_ENV = "ROBOSIM_ALLOW_MAP_OUTSIDE"


def allowed_outside() -> bool:
    """Whether ``ROBOSIM_ALLOW_MAP_OUTSIDE=1`` lifts the confinement rule."""
    return os.environ.get(ALLOW_MAP_OUTSIDE_ENV) == "1"


class LimitError(RobosimError):
    """An input larger than a limit: ``str()`` gives the estimate, the limit, how to raise it."""


def default(name: str) -> int:
    """The default of limit ``name`` (an environment variable of :data:`LIMITS`)."""
    return _DEFAULTS[name]


def limit(name: str) -> int:
    """The value of limit ``name`` (an environment variable of :data:`LIMITS`): the
    environment's if set (a whole number; at least 1), else the default."""
    text = os.environ.get(name, "")
    if not text:
        return _DEFAULTS[name]
    try:
        v = parse_float(text)
        if not (math.isfinite(v) and v == int(v)):
            raise ValueError(text)
    except (ValueError, OverflowError):
        raise LimitError(f"{name}: expected a whole number (1e5 and 100000 alike), got "
                         f"{text[:40]!r}") from None
    return max(1, min(int(v), INT64_MAX))


#: The whole numbers every reader takes: what SQLite's INTEGER and numpy's int64 hold.
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
_INT_TEXT = re.compile(r"[-+]?[0-9]+")
_FLOAT_TEXT = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
                         r"|[-+]?(?:inf|infinity|nan)", re.IGNORECASE)


def parse_int(text: str) -> int:
    """``text`` (surrounding spaces allowed) as a whole number in decimal digits with an
    optional sign, within :data:`INT64_MIN` .. :data:`INT64_MAX`: the one parser of whole
    numbers in text robosim reads (a map header, a scenario, an option, a limit). Python's
    ``int`` would also take ``0_8`` (8) and digits of other scripts. Raises ``ValueError``
    with a short reason."""
    t = text.strip()
    if len(t) > 21 or not _INT_TEXT.fullmatch(t):
        raise ValueError("not a whole number")
    v = int(t)
    if not INT64_MIN <= v <= INT64_MAX:
        raise ValueError(f"beyond the 64-bit range {INT64_MIN} .. {INT64_MAX}")
    return v


def parse_float(text: str) -> float:
    """``text`` (surrounding spaces allowed) as a number: decimal digits with an optional
    point, exponent and sign, or ``inf``/``nan`` (the caller decides whether those are
    allowed); not Python's ``1_0``. Raises ``ValueError``."""
    t = text.strip()
    if len(t) > 400 or not _FLOAT_TEXT.fullmatch(t):
        raise ValueError("not a number")
    return float(t)


def _shown(value: int, unit: str) -> str:
    """``value`` as the table shows it: bytes in binary units (KiB, MiB, ...), else the count
    with thousands separators."""
    return _bytes(value) if unit == "bytes" else f"{value:,}"


def limits_table() -> str:
    """The text ``robosim limits`` prints: each limit of :data:`LIMITS` with its default, the
    value in force (the environment's, if set) and its variable, then the fixed bound on
    coordinates and the switch that lets a world read files outside its folder. Raises
    :class:`LimitError` when a variable set is not a whole number."""
    rows = [("limit", "default", "in force", "variable")]
    for lim in LIMITS:
        rows.append((lim.what, _shown(lim.default, lim.unit), _shown(limit(lim.variable), lim.unit),
                     lim.variable))
    coord = f"{MAX_COORD_M:g} m"
    rows.append(("coordinates and lengths in a world", coord, coord, "(fixed)"))
    cell = f"{MIN_CELL_M:g} m"
    rows.append(("the smallest cell of a grid or map", cell, cell, "(fixed)"))
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r[:3], widths, strict=True)) + "  " + r[3]
             for r in rows]
    outside = "yes" if allowed_outside() else "no"
    lines += [
        "",
        "Each size is checked before anything is allocated. Raise a limit by setting its",
        "variable to a whole number (bytes for sizes in bytes), e.g.",
        "    ROBOSIM_MAX_GRID_CELLS=100000000 robosim run w.yaml",
        f"A world reads files only within its folder unless {ALLOW_MAP_OUTSIDE_ENV}=1 (in force: "
        f"{outside}).",
    ]
    return "\n".join(lines)


def _bytes(n: float) -> str:
    for unit, k in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= k:
            return f"{n / k:.3g} {unit}"
    return f"{n:.0f} bytes"


def check(what: str, value: float, name: str, *, unit: str = "",
          bytes_each: float | None = None) -> None:
    """Raise :class:`LimitError` when ``value`` exceeds limit ``name``; ``what`` is the prefix
    (``"grid of"``), ``bytes_each`` turns the count into a memory estimate."""
    cap = limit(name)
    if not value <= cap:  # NaN too
        need = f" would need {_bytes(value * bytes_each)}" if bytes_each else ""
        unit = f" {unit}" if unit else ""
        raise LimitError(f"{what} {value:.3g}{unit}{need}; the limit is {cap:,}, raise it "
                         f"with {name}=N (`robosim limits`)")


def check_count(n: int, *, what: str, unit: str = "jobs") -> None:
    """Raise :class:`LimitError` when ``n`` (jobs of a command, or the numbers of a range
    counted from its two ends before it is expanded) exceeds ``ROBOSIM_MAX_JOBS``: a typo such
    as ``--seeds 0-99999999`` is answered at once, not after building 10**8 jobs. ``what``
    names where the count came from."""
    check(what, n, "ROBOSIM_MAX_JOBS", unit=unit)


#: The files a command has read, while :func:`inputs_recorded` is on: ``(st_dev, st_ino)`` ->
#: (the path as given, what it is), so that an output on any of them, by any name (a symbolic
#: or hard link), is refused (:func:`robosim.outputs.check_not_inputs`).
_INPUTS: contextvars.ContextVar[dict[tuple[int, int], tuple[str, str]] | None] = \
    contextvars.ContextVar("robosim_inputs", default=None)


@contextlib.contextmanager
def inputs_recorded() -> Iterator[dict[tuple[int, int], tuple[str, str]]]:
    """Within the block, every file :func:`check_input_file` passes (or :func:`note_input`
    names) is recorded in the mapping yielded; the command line runs each command in one."""
    token = _INPUTS.set({})
    try:
        yield _INPUTS.get()  # type: ignore[misc]
    finally:
        _INPUTS.reset(token)


def inputs_read() -> dict[tuple[int, int], tuple[str, str]]:
    """The files recorded so far (see :func:`inputs_recorded`); empty outside one."""
    return dict(_INPUTS.get() or {})


def note_input(path: Path, what: str, st: os.stat_result | None = None) -> None:
    """Record ``path`` (``what``: ``"world file"``) as read by this command, if recording
    (:func:`inputs_recorded`); a file that cannot be examined is not recorded."""
    seen = _INPUTS.get()
    if seen is None:
        return
    try:
        st = st or os.stat(path)
    except OSError:
        return
    seen.setdefault((st.st_dev, st.st_ino), (str(path), what))


def check_input_file(path: Path, what: str) -> int:
    """Before reading ``path``: a regular file (not a folder, FIFO or device: reading those
    blocks or never ends) of at most ``ROBOSIM_MAX_FILE_BYTES``. Returns its size in bytes;
    raises :class:`LimitError` (``what`` names it: ``"world file"``). A missing file raises
    ``FileNotFoundError`` for the caller's own message. The file is recorded as read
    (:func:`note_input`)."""
    st = os.stat(path)  # follows links: a link to a regular file is fine to read
    note_input(path, what, st)
    if stat.S_ISDIR(st.st_mode):
        raise LimitError(f"{path}: is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise LimitError(f"{path}: is not a regular file (a FIFO, device or socket); robosim "
                         f"reads a {what} only from a regular file")
    cap = limit("ROBOSIM_MAX_FILE_BYTES")
    if st.st_size > cap:
        raise LimitError(f"{path}: {what} of {_bytes(st.st_size)}; the limit is {_bytes(cap)}, "
                         "raise it with ROBOSIM_MAX_FILE_BYTES=N (`robosim limits`)")
    return st.st_size


def check_npz_unpacked(path: Path, what: str) -> None:
    """Before ``np.load`` of the ``.npz`` at ``path``: its members' unpacked sizes, as the
    archive's headers declare them (Python's zipfile never inflates a member beyond its declared
    size), at most ``ROBOSIM_MAX_UNPACKED_BYTES`` together. A 64 MiB file of zeros deflates from
    about 64 GiB. Raises :class:`LimitError`; a file that is no zip archive passes (``np.load``
    then says what it is)."""
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
            total = sum(info.file_size for info in infos)
            cap = limit("ROBOSIM_MAX_UNPACKED_BYTES")
            if total > cap:
                raise LimitError(f"{path}: {what} whose arrays unpack to {_bytes(total)}; the "
                                 f"limit is {_bytes(cap)}, raise it with "
                                 "ROBOSIM_MAX_UNPACKED_BYTES=N (`robosim limits`)")
            for info in infos:
                _check_npy_header(z, info, path, what)
    except (zipfile.BadZipFile, OSError, EOFError):
        return


def _check_npy_header(z: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path, what: str) -> None:
    """A member's ``.npy`` header read first: numpy allocates the shape it declares before
    reading the data, so a header declaring 10**12 elements over a few bytes would ask for
    terabytes. Refuses a shape whose bytes exceed what the member holds; a member that is no
    ``.npy`` passes (``np.load`` names it)."""
    import numpy as np  # here: the limits module is imported by everything, numpy need not be

    fmt = np.lib.format
    try:
        with z.open(info) as f:
            major, _ = fmt.read_magic(f)
            read = fmt.read_array_header_1_0 if major == 1 else fmt.read_array_header_2_0
            shape, _, dtype = read(f, max_header_size=10_000)
            header = f.tell()
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, TypeError, SyntaxError):
        return
    need = math.prod(shape) * max(1, dtype.itemsize)
    if need > info.file_size - header:
        name = info.filename.removesuffix(".npy")[:40]
        shown = "x".join(map(str, shape)) if len(shape) <= 8 else f"{len(shape)} axes"
        raise LimitError(f"{path}: {what}: array {name!r} declares a shape of {shown} "
                         f"{dtype.str[:12]} ({_bytes(need)}) but holds "
                         f"{_bytes(max(0, info.file_size - header))}: a damaged or crafted "
                         "file")


def raster_cells(*, width_m: float, height_m: float, cell_m: float) -> float:
    """The cells of a raster of ``width_m`` x ``height_m`` (metres) in square cells of
    ``cell_m`` metres, as a float computed without building anything (``inf`` when it
    overflows, NaN for a NaN)."""
    nx, ny = width_m / cell_m, height_m / cell_m
    if not (math.isfinite(nx) and math.isfinite(ny)):
        return math.inf if nx == nx and ny == ny else math.nan
    return float(math.ceil(nx)) * float(math.ceil(ny))


def check_cell(what: str, cell_m: float) -> None:
    """Raise :class:`LimitError` unless ``cell_m`` is a finite size of at least
    :data:`MIN_CELL_M` metres; ``what`` names it (``"grid.cell_size"``)."""
    if not (math.isfinite(cell_m) and cell_m >= MIN_CELL_M):
        raise LimitError(f"{what}: cells of {cell_m:g} m are below the smallest robosim takes, "
                         f"{MIN_CELL_M:g} m (fixed: float precision; `robosim limits`)")


def check_raster(what: str, *, width_m: float, height_m: float, cell_m: float,
                 name: str = "ROBOSIM_MAX_GRID_CELLS") -> None:
    """Before a raster of ``width_m`` x ``height_m`` in cells of ``cell_m`` (metres) is built:
    the cell at least :data:`MIN_CELL_M` and the count within limit ``name``; raises
    :class:`LimitError` with the estimate (``what``: ``"the reach raster"``)."""
    check_cell(what, cell_m)
    try:
        check(f"{what}: a raster of", raster_cells(width_m=width_m, height_m=height_m,
                                                    cell_m=cell_m), name, unit="cells",
              bytes_each=GRID_BYTES_PER_CELL)
    except LimitError as exc:
        raise LimitError(f"{exc} ({width_m:g} x {height_m:g} m in cells of {cell_m:g} m)") \
            from None

"""The sizes robosim allows, checked before anything is allocated, each with the environment
variable that raises it. A message states the estimate, the limit and how to raise it.

| limit | default | variable |
|---|---|---|
| grid cells | 25,000,000 (~1.5 GiB) | ``ROBOSIM_MAX_GRID_CELLS`` |
| echo memory steps (``3 s / limits.dt``) | 30,000 | ``ROBOSIM_MAX_ECHO_STEPS`` |
| map pixels | 50,000,000 | ``ROBOSIM_MAX_MAP_PIXELS`` |
| wall capsules | 2,000,000 | ``ROBOSIM_MAX_WALLS`` |
| input file size (world, map, scenario) | 64 MiB | ``ROBOSIM_MAX_FILE_BYTES`` |
| an ``.npz``'s arrays unpacked (trace, BARN set) | 1 GiB | ``ROBOSIM_MAX_UNPACKED_BYTES`` |
| YAML nodes after alias expansion | 1,000,000 | ``ROBOSIM_MAX_YAML_NODES`` |
| YAML nesting depth | 64 | ``ROBOSIM_MAX_YAML_DEPTH`` |
| jobs of a command (a range counted from its ends) | 1,000,000 | ``ROBOSIM_MAX_JOBS`` |
| coordinates, lengths | 1e7 m (10,000 km) | (fixed: float precision) |

Frames of a recording: :mod:`robosim.outputs` (``ROBOSIM_MAX_FRAMES``). See docs/limits.md.
"""

from __future__ import annotations

import os
import stat
import zipfile
from pathlib import Path

from robosim.errors import RobosimError

#: Bytes the grid and a planner hold per cell (masses 3 x 8, decisions 1, the planner's cost,
#: distance and flags ~40): what the memory estimate in messages uses.
GRID_BYTES_PER_CELL = 64
#: The largest coordinate or length a world may give, metres: beyond it float64 steps exceed a
#: micrometre and the geometry's arithmetic overflows or divides by zero.
MAX_COORD_M = 1e7

_DEFAULTS: dict[str, int] = {
    "ROBOSIM_MAX_GRID_CELLS": 25_000_000,
    "ROBOSIM_MAX_ECHO_STEPS": 30_000,
    "ROBOSIM_MAX_MAP_PIXELS": 50_000_000,
    "ROBOSIM_MAX_WALLS": 2_000_000,
    "ROBOSIM_MAX_FILE_BYTES": 64 * 2**20,
    "ROBOSIM_MAX_UNPACKED_BYTES": 2**30,
    "ROBOSIM_MAX_YAML_NODES": 1_000_000,
    "ROBOSIM_MAX_YAML_DEPTH": 64,
    "ROBOSIM_MAX_JOBS": 1_000_000,
}


class LimitError(RobosimError):
    """An input larger than a limit: ``str()`` gives the estimate, the limit, how to raise it."""


def limit(name: str) -> int:
    """The value of limit ``name`` (an environment variable of :data:`_DEFAULTS`)."""
    text = os.environ.get(name, "")
    if not text:
        return _DEFAULTS[name]
    try:
        return max(1, int(float(text)))
    except (ValueError, OverflowError):
        raise LimitError(f"{name}: expected a whole number, got {text!r}") from None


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
                         f"with {name}=N (docs/limits.md)")


def check_count(n: int, *, what: str, unit: str = "jobs") -> None:
    """Raise :class:`LimitError` when ``n`` (jobs of a command, or the numbers of a range
    counted from its two ends before it is expanded) exceeds ``ROBOSIM_MAX_JOBS``: a typo such
    as ``--seeds 0-99999999`` is answered at once, not after building 10**8 jobs. ``what``
    names where the count came from."""
    check(what, n, "ROBOSIM_MAX_JOBS", unit=unit)


def check_input_file(path: Path, what: str) -> int:
    """Before reading ``path``: a regular file (not a folder, FIFO or device: reading those
    blocks or never ends) of at most ``ROBOSIM_MAX_FILE_BYTES``. Returns its size in bytes;
    raises :class:`LimitError` (``what`` names it: ``"world file"``). A missing file raises
    ``FileNotFoundError`` for the caller's own message."""
    st = os.stat(path)  # follows links: a link to a regular file is fine to read
    if stat.S_ISDIR(st.st_mode):
        raise LimitError(f"{path}: is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise LimitError(f"{path}: is not a regular file (a FIFO, device or socket); robosim "
                         f"reads a {what} only from a regular file")
    cap = limit("ROBOSIM_MAX_FILE_BYTES")
    if st.st_size > cap:
        raise LimitError(f"{path}: {what} of {_bytes(st.st_size)}; the limit is {_bytes(cap)}, "
                         "raise it with ROBOSIM_MAX_FILE_BYTES=N (docs/limits.md)")
    return st.st_size


def check_npz_unpacked(path: Path, what: str) -> None:
    """Before ``np.load`` of the ``.npz`` at ``path``: its members' unpacked sizes, as the
    archive's headers declare them (Python's zipfile never inflates a member beyond its declared
    size), at most ``ROBOSIM_MAX_UNPACKED_BYTES`` together. A 64 MiB file of zeros deflates from
    about 64 GiB. Raises :class:`LimitError`; a file that is no zip archive passes (``np.load``
    then says what it is)."""
    try:
        with zipfile.ZipFile(path) as z:
            total = sum(info.file_size for info in z.infolist())
    except (zipfile.BadZipFile, OSError, EOFError, ValueError):
        return
    cap = limit("ROBOSIM_MAX_UNPACKED_BYTES")
    if total > cap:
        raise LimitError(f"{path}: {what} whose arrays unpack to {_bytes(total)}; the limit is "
                         f"{_bytes(cap)}, raise it with ROBOSIM_MAX_UNPACKED_BYTES=N "
                         "(docs/limits.md)")

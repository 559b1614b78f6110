"""Occupancy maps (Moving AI ``.map``, numpy ``.npy``) as wall geometry.

A map is a 2-D bool array ``occ[row, col]``, True = blocked, row 0 = the top row as written in
the file. ``occupancy_capsules`` turns it into the outlines of its blocked regions: capsules on
the cell boundaries, one per maximal straight run of blocked/free edges, which is what the sonars
see and what the robot hits.

Cell (row i, col j) of an ``H``-row map with cell size ``c`` and origin ``(ox, oy)`` covers
``x in [ox + j c, ox + (j+1) c]``, ``y in [oy + (H-1-i) c, oy + (H-i) c]`` (metres): row 0 at
the top, the world's +y up.

Errors are ``MapError`` (a ``ValueError``) with one message naming the file and, where it helps,
the line and column (1-based, as an editor shows them).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robosim.errors import MapError, RegistryError
from robosim.geometry import Capsules
from robosim.registry import Registry

__all__ = [
    "MAP_FORMATS",
    "register_map_format",
    "unregister_map_format",
    "MOVINGAI_BLOCKED",
    "MOVINGAI_FREE",
    "MovingAIProblem",
    "cell_center_world",
    "occupancy_capsules",
    "read_map",
    "read_movingai",
    "read_npy",
    "read_scen",
]

#: Moving AI terrain characters: passable and impassable.
MOVINGAI_FREE: str = ".GS"
MOVINGAI_BLOCKED: str = "@OTW"


# --------------------------------------------------------------------------------------------
# Readers


def _read_text(path: Path) -> str:
    if not path.exists():
        raise MapError(f"{path}: no such file")
    if not path.is_file():
        raise MapError(f"{path}: not a file")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None


def read_movingai(path: Path) -> np.ndarray:
    """Read a Moving AI ``.map``: header ``type octile``, ``height H``, ``width W``, ``map``,
    then ``H`` rows of ``W`` characters. Returns ``(H, W)`` bool, True = blocked (``@ O T W``),
    False = free (``. G S``)."""
    path = Path(path)
    lines = _read_text(path).splitlines()
    header: dict[str, int | str] = {}
    n = 0  # index of the next line to read
    while True:
        if n >= len(lines):
            if not header:
                raise MapError(f"{path}: empty file, expected a header starting 'type octile'")
            raise MapError(f"{path}: header has no 'map' line (it must end the header)")
        raw = lines[n].strip()
        n += 1
        if not raw:
            continue
        words = raw.split()
        key = words[0].lower()
        if key == "map" and len(words) == 1:
            break
        if key not in ("type", "height", "width") or len(words) != 2:
            raise MapError(
                f"{path}: line {n}: bad header line {raw!r}; expected 'type octile', "
                "'height H', 'width W', then 'map'"
            )
        if key in header:
            raise MapError(f"{path}: line {n}: header key {key!r} given twice")
        if key == "type":
            header[key] = words[1]
        else:
            try:
                value = int(words[1])
            except ValueError:
                raise MapError(
                    f"{path}: line {n}: {key} must be an integer, got {words[1]!r}"
                ) from None
            if value < 0:
                raise MapError(f"{path}: line {n}: {key} must be >= 0, got {value}")
            header[key] = value
    missing = [k for k in ("type", "height", "width") if k not in header]
    if missing:
        raise MapError(f"{path}: header is missing {', '.join(repr(k) for k in missing)}")
    if header["type"] != "octile":
        raise MapError(f"{path}: map type {header['type']!r} is not supported (only 'octile')")
    height, width = int(header["height"]), int(header["width"])
    if height == 0 or width == 0:
        raise MapError(f"{path}: empty map (height {height}, width {width})")

    first = n  # 0-based index of the first map row's line
    rows = [ln.rstrip() for ln in lines[first:]]
    while rows and not rows[-1]:
        rows.pop()  # trailing blank lines are harmless
    if len(rows) != height:
        raise MapError(f"{path}: header says height {height} but the map has {len(rows)} rows")
    for k, row in enumerate(rows):
        if len(row) != width:
            raise MapError(
                f"{path}: line {first + k + 1}: row {k + 1} has {len(row)} cells, expected {width}"
            )
    codes = np.frombuffer("".join(rows).encode("utf-32-le"), dtype=np.uint32).reshape(height, width)
    blocked = np.isin(codes, [ord(ch) for ch in MOVINGAI_BLOCKED])
    free = np.isin(codes, [ord(ch) for ch in MOVINGAI_FREE])
    bad = ~(blocked | free)
    if bad.any():
        i, j = np.unravel_index(int(np.argmax(bad)), bad.shape)
        raise MapError(
            f"{path}: line {first + i + 1}, column {j + 1}: unknown character "
            f"{chr(int(codes[i, j]))!r} (free: {' '.join(MOVINGAI_FREE)}; "
            f"blocked: {' '.join(MOVINGAI_BLOCKED)})"
        )
    return blocked


def read_npy(path: Path) -> np.ndarray:
    """Read a 2-D numpy array (bool or integer; nonzero = blocked) from ``.npy``, without
    pickles. Returns ``(rows, cols)`` bool, row 0 the top of the map."""
    path = Path(path)
    if not path.exists():
        raise MapError(f"{path}: no such file")
    if not path.is_file():
        raise MapError(f"{path}: not a file")
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise MapError(f"{path}: not a readable .npy array ({exc})") from None
    if not isinstance(arr, np.ndarray):  # an .npz archive
        if hasattr(arr, "close"):
            arr.close()
        raise MapError(f"{path}: expected a single .npy array, got an .npz archive")
    if arr.ndim != 2:
        raise MapError(f"{path}: expected a 2-D array, got shape {arr.shape}")
    if not (arr.dtype == np.bool_ or np.issubdtype(arr.dtype, np.integer)):
        raise MapError(f"{path}: expected a bool or integer array, got dtype {arr.dtype}")
    if arr.size == 0:
        raise MapError(f"{path}: empty map (shape {arr.shape})")
    return np.ascontiguousarray(arr != 0)


MapReader = Callable[[Path], np.ndarray]

#: Map readers by format name; each takes a path and returns ``(rows, cols)`` bool, True =
#: blocked, row 0 = the top row, or raises :class:`~robosim.errors.MapError`.
MAP_FORMATS: Registry[MapReader] = Registry("map format")
#: File extensions (lower case, with the dot) that ``read_map(fmt="auto")`` recognises.
_EXTENSIONS: dict[str, str] = {}


def register_map_format(name: str, reader: MapReader | str, *,
                        extensions: tuple[str, ...] = ()) -> None:
    """Register a map reader (or its ``"module:attr"`` entry point) under ``name``, chosen by
    ``auto`` for files with one of ``extensions`` (e.g. ``(".pgm",)``); a taken name or
    extension is refused."""
    exts = tuple(e.lower() for e in extensions)
    for e in exts:
        if not e.startswith(".") or e in _EXTENSIONS:
            raise RegistryError(f"map format {name!r}: extension {e!r} is taken or has no dot")
    MAP_FORMATS.register(name, reader)
    _EXTENSIONS.update(dict.fromkeys(exts, name))


def unregister_map_format(name: str) -> None:
    """Remove the map format ``name`` and its extensions (for tests and interactive sessions)."""
    MAP_FORMATS.unregister(name)
    for ext in [e for e, n in _EXTENSIONS.items() if n == name]:
        del _EXTENSIONS[ext]


register_map_format("movingai", "robosim.world.maps:read_movingai", extensions=(".map",))
register_map_format("npy", "robosim.world.maps:read_npy", extensions=(".npy",))


def read_map(path: str | Path, fmt: str = "auto") -> np.ndarray:
    """Read an occupancy map: ``(rows, cols)`` bool, True = blocked, row 0 = the top row.

    ``fmt`` is a key of ``MAP_FORMATS`` or ``"auto"`` (by extension: ``.map`` -> movingai,
    ``.npy`` -> npy). Raises ``MapError``."""
    path = Path(path)
    known = ", ".join(MAP_FORMATS.names())
    if fmt == "auto":
        fmt_name = _EXTENSIONS.get(path.suffix.lower())
        if fmt_name is None:
            exts = ", ".join(f"{e} ({f})" for e, f in _EXTENSIONS.items())
            raise MapError(
                f"{path}: cannot tell the map format from the extension {path.suffix!r}; "
                f"known extensions: {exts}; or pass fmt= one of: {known}"
            )
    elif fmt in MAP_FORMATS:
        fmt_name = fmt
    else:
        raise MapError(f"{path}: unknown map format {fmt!r}; known formats: {known}")
    return MAP_FORMATS.get(fmt_name)(path)


# --------------------------------------------------------------------------------------------
# Outlines


def _runs(kind: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximal runs of equal nonzero values along axis 1 of ``kind (L, n)``.
    Returns (line index, first index, last index) per run, row-major order."""
    lines = kind.shape[0]
    padded = np.zeros((lines, kind.shape[1] + 2), dtype=kind.dtype)
    padded[:, 1:-1] = kind
    mid = padded[:, 1:-1]
    starts = (mid != 0) & (mid != padded[:, :-2])
    ends = (mid != 0) & (mid != padded[:, 2:])
    line, first = np.nonzero(starts)
    _, last = np.nonzero(ends)  # same runs, same row-major order
    return line, first, last


def occupancy_capsules(
    occ: np.ndarray,
    *,
    cell_size_m: float,
    origin_m: tuple[float, float] = (0.0, 0.0),
    radius_m: float = 0.01,
) -> Capsules:
    """The outlines of the blocked regions of ``occ (rows, cols)`` (True/nonzero = blocked) as
    capsules of radius ``radius_m`` (metres) lying on the cell boundaries.

    Every edge between a blocked cell and a free cell (or the outside of the map, which counts
    as free) is covered; edges between two blocked cells give nothing. Collinear edges are merged
    into maximal runs that keep the blocked side on the same side, so a straight wall face of
    10 cells is one capsule. Each capsule runs with the blocked cells on its left (outer outlines
    counter-clockwise, holes clockwise). ``cell_size_m`` is the side of a cell and ``origin_m``
    the world position (metres) of the map's lower-left corner."""
    occ = np.asarray(occ)
    if occ.ndim != 2:
        raise ValueError(f"occupancy_capsules: expected a 2-D map, got shape {occ.shape}")
    if not (math.isfinite(cell_size_m) and cell_size_m > 0.0):
        raise ValueError(f"occupancy_capsules: cell_size_m must be > 0, got {cell_size_m}")
    if not (math.isfinite(radius_m) and radius_m >= 0.0):
        raise ValueError(f"occupancy_capsules: radius_m must be >= 0, got {radius_m}")
    ox, oy = (float(v) for v in origin_m)
    h, w = occ.shape
    c = float(cell_size_m)
    pad = np.zeros((h + 2, w + 2), dtype=np.int8)
    pad[1:-1, 1:-1] = occ != 0

    # Horizontal boundary line k (0..h) lies between map rows k-1 and k, at y = oy + (h-k) c.
    # +1: blocked below (row k) and free above; -1: blocked above.
    hk = pad[1:, 1:-1] - pad[:-1, 1:-1]  # (h+1, w)
    k, j0, j1 = _runs(hk)
    y = oy + (h - k) * c
    xl, xr = ox + j0 * c, ox + (j1 + 1) * c
    below = hk[k, j0] > 0
    # Blocked on the left of a->b: blocked below -> run towards -x; blocked above -> +x.
    h_a = np.column_stack([np.where(below, xr, xl), y])
    h_b = np.column_stack([np.where(below, xl, xr), y])

    # Vertical boundary line k (0..w) lies between map cols k-1 and k, at x = ox + k c.
    # +1: blocked on the right (col k), free on the left; -1: blocked on the left.
    vk = pad[1:-1, 1:] - pad[1:-1, :-1]  # (h, w+1)
    k, i0, i1 = _runs(vk.T)
    x = ox + k * c
    y_top, y_bot = oy + (h - i0) * c, oy + (h - 1 - i1) * c
    right = vk[i0, k] > 0
    # Blocked on the right -> run towards -y; blocked on the left -> +y.
    v_a = np.column_stack([x, np.where(right, y_top, y_bot)])
    v_b = np.column_stack([x, np.where(right, y_bot, y_top)])

    a = np.concatenate([h_a, v_a]).reshape(-1, 2)
    b = np.concatenate([h_b, v_b]).reshape(-1, 2)
    return Capsules(a, b, np.full(len(a), float(radius_m)))


# --------------------------------------------------------------------------------------------
# Scenarios


@dataclass(frozen=True)
class MovingAIProblem:
    """One Moving AI scenario line. Cells are (col, row) = (x, y) from the top-left corner;
    ``optimal_length`` is in cells (8-connected, diagonals sqrt 2, no corner cutting)."""

    bucket: int
    map_name: str
    width: int
    height: int
    start_col: int
    start_row: int
    goal_col: int
    goal_row: int
    optimal_length: float


_SCEN_FIELDS = (
    "bucket",
    "map",
    "width",
    "height",
    "start_x",
    "start_y",
    "goal_x",
    "goal_y",
    "optimal_length",
)


def read_scen(path: str | Path) -> list[MovingAIProblem]:
    """Read a Moving AI ``.scen``: ``version 1`` then one problem per line, tab-separated
    ``bucket map width height start_x start_y goal_x goal_y optimal_length``. Raises
    ``MapError`` naming the file and line."""
    path = Path(path)
    lines = _read_text(path).splitlines()
    n_first = next((k for k, ln in enumerate(lines) if ln.strip()), None)
    if n_first is None:
        raise MapError(f"{path}: empty file, expected 'version 1'")
    words = lines[n_first].split()
    if len(words) != 2 or words[0].lower() != "version" or words[1] not in ("1", "1.0"):
        raise MapError(
            f"{path}: line {n_first + 1}: bad version line {lines[n_first].strip()!r}; "
            "expected 'version 1'"
        )
    problems: list[MovingAIProblem] = []
    for k in range(n_first + 1, len(lines)):
        line = lines[k].rstrip("\r\n")
        if not line.strip():
            continue
        where = f"{path}: line {k + 1}"
        fields = line.strip().split("\t")
        if len(fields) != len(_SCEN_FIELDS):
            fields = line.split()  # some files use spaces
        if len(fields) != len(_SCEN_FIELDS):
            raise MapError(
                f"{where}: expected {len(_SCEN_FIELDS)} tab-separated fields "
                f"({' '.join(_SCEN_FIELDS)}), got {len(fields)}"
            )
        ints: dict[str, int] = {}
        for name, text in zip(_SCEN_FIELDS, fields, strict=True):
            if name in ("map", "optimal_length"):
                continue
            try:
                ints[name] = int(text)
            except ValueError:
                raise MapError(f"{where}: {name} must be an integer, got {text!r}") from None
        try:
            opt = float(fields[-1])
        except ValueError:
            raise MapError(
                f"{where}: optimal_length must be a number, got {fields[-1]!r}"
            ) from None
        if not (math.isfinite(opt) and opt >= 0.0):
            raise MapError(f"{where}: optimal_length must be finite and >= 0, got {opt}")
        width, height = ints["width"], ints["height"]
        if width <= 0 or height <= 0:
            raise MapError(f"{where}: width and height must be > 0, got {width} x {height}")
        for end in ("start", "goal"):
            cx, cy = ints[f"{end}_x"], ints[f"{end}_y"]
            if not (0 <= cx < width and 0 <= cy < height):
                raise MapError(
                    f"{where}: {end} ({cx}, {cy}) lies outside the {width} x {height} map"
                )
        problems.append(
            MovingAIProblem(
                bucket=ints["bucket"],
                map_name=fields[1],
                width=width,
                height=height,
                start_col=ints["start_x"],
                start_row=ints["start_y"],
                goal_col=ints["goal_x"],
                goal_row=ints["goal_y"],
                optimal_length=opt,
            )
        )
    return problems


def cell_center_world(
    row: int,
    col: int,
    *,
    height: int,
    cell_size_m: float,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> tuple[float, float]:
    """World position (metres) of the centre of map cell (row, col) of a map ``height`` rows
    tall, with row 0 at the top, cells ``cell_size_m`` wide and the map's lower-left corner at
    ``origin_m`` (the same frame as ``occupancy_capsules``)."""
    ox, oy = origin_m
    return (
        float(ox) + (col + 0.5) * cell_size_m,
        float(oy) + (height - row - 0.5) * cell_size_m,
    )

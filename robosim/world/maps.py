"""Occupancy maps (Moving AI ``.map``, numpy ``.npy``, ROS map_server ``.yaml``, Stage
bitmaps) as wall geometry.

A map is a 2-D bool array ``occ[row, col]``, True = blocked, row 0 = the top row as written in
the file. ``occupancy_capsules`` turns it into the outlines of its blocked regions: capsules on
the cell boundaries, one per maximal straight run of blocked/free edges, which is what the sonars
see and what the robot hits.

Cell (row i, col j) of an ``H``-row map with cell size ``c`` and origin ``(ox, oy)`` covers
``x in [ox + j c, ox + (j+1) c]``, ``y in [oy + (H-1-i) c, oy + (H-i) c]`` (metres): row 0 at
the top, the world's +y up. A map may be rotated by ``yaw`` about its origin, and its cells may
be wider than tall (a Stage bitmap stretched to its model's size): see :class:`PlacedMap`.

A reader (registered with :func:`register_map_format`) returns either the bool array or a
:class:`MapData`: the blocked cells, the cells it could not tell (unknown), and what the file
says of its own placement (a ROS map's resolution and origin); :func:`place_map` turns that,
with the world file's ``map`` keys, into a :class:`PlacedMap`, cleaned as docs/buildings.md
describes (unknown cells solid or free, speckles removed).

Errors are ``MapError`` (a ``ValueError``) with one message naming the file and, where it helps,
the line and column (1-based, as an editor shows them).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robosim._jit import njit
from robosim.errors import MapError, RegistryError
from robosim.geometry import Capsules
from robosim.limits import parse_float, parse_int
from robosim.registry import Registry

__all__ = [
    "MAP_FORMATS",
    "register_map_format",
    "unregister_map_format",
    "MapData",
    "PlacedMap",
    "place_map",
    "read_map_data",
    "remove_speckles",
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


def _check_file(path: Path, what: str = "map file", where: str | None = None) -> None:
    """Before reading ``path``: it exists and is a regular file of at most
    ``ROBOSIM_MAX_FILE_BYTES`` (a FIFO would block, ``/dev/zero`` never end); else MapError,
    starting ``where`` when given. Only the path goes in the message, never the content."""
    from robosim.limits import LimitError, check_input_file

    head = f"{where}: " if where else ""
    try:
        check_input_file(path, what)
    except FileNotFoundError:
        raise MapError(f"{where}: no such file: {path}" if where else f"{path}: no such file") \
            from None
    except LimitError as exc:
        raise MapError(f"{head}{exc}") from None
    except OSError as exc:
        raise MapError(f"{head}{path}: cannot read it: {exc.strerror or exc}") from None


def check_map_pixels(rows: int, cols: int, path: Path) -> None:
    """Refuse a map of more than ``ROBOSIM_MAX_MAP_PIXELS`` cells before it is decoded."""
    from robosim.limits import LimitError, check

    try:
        check("a map of", float(rows) * float(cols), "ROBOSIM_MAX_MAP_PIXELS", unit="pixels",
              bytes_each=48)
    except LimitError as exc:
        raise MapError(f"{path}: {exc} ({cols} x {rows})") from None


def _excerpt(text: str, n: int = 16) -> str:
    """``text`` quoted for a message, cut to ``n`` characters: enough to recognise a typo, too
    little to leak a file that is not a map (messages name paths, not contents)."""
    return repr(text if len(text) <= n else text[:n] + "...")


def _read_text(path: Path) -> str:
    _check_file(path)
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
                f"{path}: line {n}: bad header line {_excerpt(raw)}; expected 'type octile', "
                "'height H', 'width W', then 'map'"
            )
        if key in header:
            raise MapError(f"{path}: line {n}: header key {key!r} given twice")
        if key == "type":
            header[key] = words[1]
        else:
            try:
                value = parse_int(words[1])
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
    _check_file(path)
    try:
        # Memory-mapped first: the shape is checked against the limit before any data is read.
        arr = np.load(path, allow_pickle=False, mmap_mode="r")
    except (ValueError, OSError, EOFError) as exc:
        raise MapError(f"{path}: not a readable .npy array ({exc})") from None
    if not isinstance(arr, np.ndarray):  # an .npz archive
        if hasattr(arr, "close"):
            arr.close()
        raise MapError(f"{path}: expected a single .npy array, got an .npz archive")
    if arr.ndim != 2:
        raise MapError(f"{path}: expected a 2-D array, got shape {arr.shape}")
    check_map_pixels(arr.shape[0], arr.shape[1], path)
    try:
        arr = np.array(arr)
    except (ValueError, OSError) as exc:  # truncated data behind a valid header
        raise MapError(f"{path}: not a readable .npy array ({exc})") from None
    if not (arr.dtype == np.bool_ or np.issubdtype(arr.dtype, np.integer)):
        raise MapError(f"{path}: expected a bool or integer array, got dtype {arr.dtype}")
    if arr.size == 0:
        raise MapError(f"{path}: empty map (shape {arr.shape})")
    return np.ascontiguousarray(arr != 0)


@dataclass(frozen=True)
class MapData:
    """What a map file holds, as a reader returns it.

    ``blocked``: ``(rows, cols)`` bool, True = occupied, row 0 = the top row. ``unknown``: the
    same shape, True where the file says neither free nor occupied (a ROS map's grey pixels),
    or ``None`` when every cell is one or the other; a cell is never both. ``cell_size_m``
    (metres per cell), ``origin_m`` (world position of the lower-left corner, metres) and
    ``yaw_rad`` (rotation about that corner, counter-clockwise): the placement the file itself
    gives (a ROS map's ``resolution`` and ``origin``), ``None`` when it gives none; the world
    file's ``map`` keys override them. ``speckle_m2``: the default area (m²) below which
    :func:`remove_speckles` removes a blocked component or fills a free one, for this kind of
    file (0: keep every cell)."""

    blocked: np.ndarray
    unknown: np.ndarray | None = None
    cell_size_m: float | None = None
    origin_m: tuple[float, float] | None = None
    yaw_rad: float | None = None
    speckle_m2: float = 0.0

    def __post_init__(self) -> None:
        blocked = np.ascontiguousarray(self.blocked, dtype=bool)
        if blocked.ndim != 2 or blocked.size == 0:
            raise ValueError(f"MapData: blocked must be a non-empty 2-D array, got shape "
                             f"{blocked.shape}")
        object.__setattr__(self, "blocked", blocked)
        if self.unknown is not None:
            unknown = np.ascontiguousarray(self.unknown, dtype=bool)
            if unknown.shape != blocked.shape:
                raise ValueError(f"MapData: unknown has shape {unknown.shape}, blocked "
                                 f"{blocked.shape}")
            if (unknown & blocked).any():
                raise ValueError("MapData: a cell cannot be both blocked and unknown")
            object.__setattr__(self, "unknown", unknown)


MapReader = Callable[[Path], "np.ndarray | MapData"]

#: Map readers by format name; each takes a path and returns either ``(rows, cols)`` bool
#: (True = blocked, row 0 = the top row) or a :class:`MapData`, or raises
#: :class:`~robosim.errors.MapError`.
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
register_map_format("ros", "robosim.world.ros:read_ros_map", extensions=(".yaml", ".yml"))
register_map_format("stage", "robosim.world.stage:read_stage_bitmap",
                    extensions=(".png", ".pgm", ".ppm", ".pnm", ".bmp", ".gif", ".jpg", ".jpeg"))


def map_format_for(path: str | Path, fmt: str = "auto") -> str:
    """The registered format name that reads ``path``: ``fmt`` itself, or for ``"auto"`` the
    one its extension names. Raises ``MapError``."""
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
        return fmt_name
    if fmt in MAP_FORMATS:
        return fmt
    raise MapError(f"{path}: unknown map format {fmt!r}; known formats: {known}")


def read_map_data(path: str | Path, fmt: str = "auto") -> MapData:
    """Read a map file as :class:`MapData` (a reader's bare array becomes ``MapData(array)``).

    ``fmt`` is a key of ``MAP_FORMATS`` or ``"auto"`` (by extension, see :func:`map_format_for`).
    Raises ``MapError``."""
    path = Path(path)
    out = MAP_FORMATS.get(map_format_for(path, fmt))(path)
    if isinstance(out, MapData):
        return out
    return MapData(np.asarray(out, dtype=bool))


def read_map(path: str | Path, fmt: str = "auto") -> np.ndarray:
    """Read an occupancy map: ``(rows, cols)`` bool, True = blocked, row 0 = the top row; cells
    a file leaves unknown count as blocked, and nothing is cleaned (see :func:`place_map`).

    ``fmt`` is a key of ``MAP_FORMATS`` or ``"auto"`` (by extension: ``.map`` -> movingai,
    ``.npy`` -> npy, ``.yaml``/``.yml`` -> ros, ``.png`` and other images -> stage). Raises
    ``MapError``."""
    data = read_map_data(path, fmt)
    if data.unknown is None:
        return data.blocked
    return data.blocked | data.unknown


def load_image(path: Path, *, where: str) -> Any:
    """The image at ``path`` opened and decoded by Pillow (a ``PIL.Image.Image``). Raises
    ``MapError`` starting ``where`` (e.g. ``"m.yaml: image"``) when it is missing or is not an
    image Pillow can decode."""
    from PIL import Image, UnidentifiedImageError

    _check_file(path, "image", where)
    try:
        im = Image.open(path)  # reads the header only
        check_map_pixels(im.size[1], im.size[0], path)
        im.load()
    except UnidentifiedImageError:
        raise MapError(f"{where}: not an image Pillow can read: {path}") from None
    except MapError:
        raise
    except Exception as exc:  # Pillow's decoders raise many kinds of error on bad data
        raise MapError(f"{where}: cannot read the image {path}: {type(exc).__name__}") from None
    return im


# --------------------------------------------------------------------------------------------
# Cleaning and placement


@njit(cache=True)
def _label(mask, diagonal):  # pragma: no cover - numba
    """Connected components of the True cells of ``mask (h, w)``: labels (0 = not in ``mask``,
    else 1..n), the size of each (index = label) and whether it touches the map's edge;
    8-connected with ``diagonal``, else 4-connected. A flood fill with an explicit stack."""
    h, w = mask.shape
    labels = np.zeros((h, w), np.int64)
    sizes = [0]
    edge = [False]
    stack = np.empty(h * w, np.int64)
    n = 0
    for i0 in range(h):
        for j0 in range(w):
            if not mask[i0, j0] or labels[i0, j0] != 0:
                continue
            n += 1
            labels[i0, j0] = n
            top = 0
            stack[0] = i0 * w + j0
            top = 1
            size = 0
            touches = False
            while top > 0:
                top -= 1
                k = stack[top]
                i, j = k // w, k % w
                size += 1
                if i == 0 or j == 0 or i == h - 1 or j == w - 1:
                    touches = True
                for di in range(-1, 2):
                    for dj in range(-1, 2):
                        if di == 0 and dj == 0:
                            continue
                        if not diagonal and di != 0 and dj != 0:
                            continue
                        a, b = i + di, j + dj
                        if 0 <= a < h and 0 <= b < w and mask[a, b] and labels[a, b] == 0:
                            labels[a, b] = n
                            stack[top] = a * w + b
                            top += 1
            sizes.append(size)
            edge.append(touches)
    return labels, np.array(sizes, np.int64), np.array(edge)


def remove_speckles(blocked: np.ndarray, *, min_cells: int) -> np.ndarray:
    """``blocked (rows, cols)`` bool with its specks removed and its pinholes filled: blocked
    components (8-connected) of fewer than ``min_cells`` cells become free, then free
    components (4-connected; 8 and 4 so that a diagonal line of blocked cells still closes a
    region) of fewer than ``min_cells`` cells that do not touch the map's edge become blocked.
    A new array; ``min_cells <= 1`` returns a copy unchanged."""
    occ = np.array(blocked, dtype=bool)
    if min_cells <= 1 or occ.size == 0:
        return occ
    labels, sizes, _ = _label(occ, True)
    small = sizes < min_cells
    small[0] = False
    occ[small[labels]] = False
    labels, sizes, edge = _label(~occ, False)
    small = (sizes < min_cells) & ~edge
    small[0] = False
    occ[small[labels]] = True
    return occ


@dataclass(frozen=True)
class PlacedMap:
    """A map's blocked cells placed in the world: ``blocked (rows, cols)`` bool (row 0 = top),
    cells ``cell_w_m`` wide (along the map's columns) and ``cell_h_m`` tall (metres), the
    lower-left corner of the map at ``origin_m`` (world, metres) and the map turned by
    ``yaw_rad`` (counter-clockwise) about that corner."""

    blocked: np.ndarray
    cell_w_m: float
    cell_h_m: float
    origin_m: tuple[float, float] = (0.0, 0.0)
    yaw_rad: float = 0.0

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the map, metres (before the rotation)."""
        rows, cols = self.blocked.shape
        return (cols * self.cell_w_m, rows * self.cell_h_m)

    def to_world(self, u_m: np.ndarray | float, v_m: np.ndarray | float
                 ) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of map-frame points (u along the columns, v up the rows from the
        lower-left corner), metres."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        u, v = np.asarray(u_m, float), np.asarray(v_m, float)
        return (self.origin_m[0] + c * u - s * v, self.origin_m[1] + s * u + c * v)

    def to_map(self, x_m: np.ndarray | float, y_m: np.ndarray | float
               ) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame (u, v) of world points, metres: the inverse of :meth:`to_world`."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        dx = np.asarray(x_m, float) - self.origin_m[0]
        dy = np.asarray(y_m, float) - self.origin_m[1]
        return (c * dx + s * dy, -s * dx + c * dy)

    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the map's four corners in the world, metres."""
        w, h = self.size_m
        x, y = self.to_world(np.array([0.0, w, w, 0.0]), np.array([0.0, 0.0, h, h]))
        return (float(x.min()), float(y.min()), float(x.max()), float(y.max()))

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        """(row, col) of the map cell holding world point (x, y), metres; ``None`` outside."""
        u, v = self.to_map(x_m, y_m)
        col = math.floor(float(u) / self.cell_w_m)
        row = self.blocked.shape[0] - 1 - math.floor(float(v) / self.cell_h_m)
        if 0 <= row < self.blocked.shape[0] and 0 <= col < self.blocked.shape[1]:
            return row, col
        return None

    def blocked_at(self, x_m: float, y_m: float) -> bool:
        """Whether world point (x, y), metres, lies in a blocked cell."""
        rc = self.cell_of(x_m, y_m)
        return rc is not None and bool(self.blocked[rc])

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        """World (x, y) of the centre of cell (row, col), metres."""
        u = (col + 0.5) * self.cell_w_m
        v = (self.blocked.shape[0] - row - 0.5) * self.cell_h_m
        x, y = self.to_world(u, v)
        return float(x), float(y)

    def capsules(self, *, radius_m: float = 0.01) -> Capsules:
        """The outlines of the blocked regions (:func:`occupancy_capsules`) in the world."""
        caps = occupancy_capsules(self.blocked, cell_size_m=self.cell_w_m,
                                  cell_height_m=self.cell_h_m, radius_m=radius_m)
        ax, ay = self.to_world(caps.a[:, 0], caps.a[:, 1])
        bx, by = self.to_world(caps.b[:, 0], caps.b[:, 1])
        return Capsules(np.column_stack([ax, ay]), np.column_stack([bx, by]), caps.radius)


def place_map(
    data: MapData,
    *,
    cell_size_m: float | None = None,
    size_m: tuple[float, float] | None = None,
    origin_m: tuple[float, float] | None = None,
    yaw_rad: float | None = None,
    unknown_solid: bool = True,
    speckle_m2: float | None = None,
) -> PlacedMap:
    """Place and clean ``data``: each of ``cell_size_m`` (square cells, metres), ``size_m``
    (the map's (width, height), metres: cells stretched to fit, as Stage does; not with
    ``cell_size_m``), ``origin_m`` and ``yaw_rad`` overrides what the file gives (``None``:
    the file's, else 1 m cells, origin (0, 0), no rotation). Unknown cells become blocked when
    ``unknown_solid``, free otherwise; then :func:`remove_speckles` with components smaller
    than ``speckle_m2`` (m²; ``None``: the file's default, ``data.speckle_m2``)."""
    rows, cols = data.blocked.shape
    if size_m is not None and cell_size_m is not None:
        raise ValueError("give the map's cell size or its size, not both")
    if size_m is not None:
        cw, ch = float(size_m[0]) / cols, float(size_m[1]) / rows
    else:
        c = cell_size_m if cell_size_m is not None else data.cell_size_m
        cw = ch = float(1.0 if c is None else c)
    from robosim.limits import LimitError, check_cell

    for cell in (cw, ch):  # one check for every placement: ROS, Stage, numpy, Moving AI
        try:
            check_cell("map cells", cell)
        except LimitError as exc:
            raise MapError(str(exc)) from None
    origin = origin_m if origin_m is not None else data.origin_m
    yaw = yaw_rad if yaw_rad is not None else data.yaw_rad
    blocked = data.blocked
    if data.unknown is not None and unknown_solid:
        blocked = blocked | data.unknown
    area = data.speckle_m2 if speckle_m2 is None else speckle_m2
    if area > 0.0:
        # Cells of that area or more stay: the count rounds up, so that a component exactly
        # the threshold's size (a 10 cm post at a 0.01 m² threshold) is kept.
        blocked = remove_speckles(blocked, min_cells=math.ceil(area / (cw * ch) - 1e-9))
    blocked = np.array(blocked, dtype=bool)
    blocked.setflags(write=False)
    return PlacedMap(blocked, cw, ch, (0.0, 0.0) if origin is None else
                     (float(origin[0]), float(origin[1])), float(yaw or 0.0))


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
    cell_height_m: float | None = None,
) -> Capsules:
    """The outlines of the blocked regions of ``occ (rows, cols)`` (True/nonzero = blocked) as
    capsules of radius ``radius_m`` (metres) lying on the cell boundaries.

    Every edge between a blocked cell and a free cell (or the outside of the map, which counts
    as free) is covered; edges between two blocked cells give nothing. Collinear edges are merged
    into maximal runs that keep the blocked side on the same side, so a straight wall face of
    10 cells is one capsule. Each capsule runs with the blocked cells on its left (outer outlines
    counter-clockwise, holes clockwise). ``cell_size_m`` is the side of a cell (its width when
    ``cell_height_m`` is given: cells ``cell_size_m`` wide and ``cell_height_m`` tall) and
    ``origin_m`` the world position (metres) of the map's lower-left corner."""
    occ = np.asarray(occ)
    if occ.ndim != 2:
        raise ValueError(f"occupancy_capsules: expected a 2-D map, got shape {occ.shape}")
    if not (math.isfinite(cell_size_m) and cell_size_m > 0.0):
        raise ValueError(f"occupancy_capsules: cell_size_m must be > 0, got {cell_size_m}")
    if not (math.isfinite(radius_m) and radius_m >= 0.0):
        raise ValueError(f"occupancy_capsules: radius_m must be >= 0, got {radius_m}")
    ch = float(cell_size_m if cell_height_m is None else cell_height_m)
    if not (math.isfinite(ch) and ch > 0.0):
        raise ValueError(f"occupancy_capsules: cell_height_m must be > 0, got {cell_height_m}")
    ox, oy = (float(v) for v in origin_m)
    h, w = occ.shape
    c = float(cell_size_m)
    pad = np.zeros((h + 2, w + 2), dtype=np.int8)
    pad[1:-1, 1:-1] = occ != 0

    # Horizontal boundary line k (0..h) lies between map rows k-1 and k, at y = oy + (h-k) ch.
    # +1: blocked below (row k) and free above; -1: blocked above.
    hk = pad[1:, 1:-1] - pad[:-1, 1:-1]  # (h+1, w)
    k, j0, j1 = _runs(hk)
    y = oy + (h - k) * ch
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
    y_top, y_bot = oy + (h - i0) * ch, oy + (h - 1 - i1) * ch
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
            f"{path}: line {n_first + 1}: bad version line {_excerpt(lines[n_first].strip())}; "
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
                ints[name] = parse_int(text)
            except ValueError:
                raise MapError(f"{where}: {name} must be an integer (64-bit), got "
                               f"{text[:40]!r}") from None
        try:
            opt = parse_float(fields[-1])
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
